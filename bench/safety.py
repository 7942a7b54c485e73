"""The safety filter's sweeps: contacts, formation and settling with the safety filter off and on.

    python -m bench.safety                 # fleet sim, 20 seeds, filter off and on (minutes)
    python -m bench.safety --networked     # fleet run in lockstep, filter on, default tracker noise, 5 seeds

Runs ``fleet sweep`` on configs/sweeps/safety/<experiment>[_networked].yaml (the four paper
experiments and two dense starts), then prints one table (markdown) and draws the figure
docs/safety.md shows. Rows stay in --out (default sweeps/safety), so a rerun only adds what is
missing.
"""

from __future__ import annotations

import argparse
import csv
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SWEEPS = ROOT / "configs" / "sweeps" / "safety"
EXPERIMENTS = ("fig08", "fig10", "fig11", "fig12", "dense10", "ring20")


def sweep(name: str, out: Path, networked: bool, sweeps: Path = SWEEPS) -> list[dict]:
    """Run (or complete) the sweep sweeps/<name>[_networked].yaml under out; its rows."""
    spec = sweeps / f"{name}{'_networked' if networked else ''}.yaml"
    folder = out / spec.stem
    cmd = [sys.executable, "-m", "fleet", "sweep", str(spec), "--out", str(folder), "--quiet"]
    if networked:
        cmd += ["--networked", "--parallel", "2"]
    subprocess.run(cmd, check=False, cwd=ROOT)
    with open(folder / "rows.csv", newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def _f(v):
    return None if v in ("", None) else float(v)


def summarise(rows: list[dict], key: str | None) -> dict:
    """Per filter setting (key: the column that holds it, None: one setting)."""
    groups: dict[str, list[dict]] = {}
    for r in rows:
        if r.get("error"):
            continue
        groups.setdefault(r.get(key, "True") if key else "True", []).append(r)
    out = {}
    for setting, rs in groups.items():
        touched = [r for r in rs if (_f(r["contacts"]) or 0) > 0]
        formed = [r for r in rs if r["formation_passed"] == "True"]
        settle = [_f(r["settling_time"]) for r in formed if _f(r["settling_time"]) is not None]
        stalled = [r for r in rs if (_f(r.get("stalled_robots")) or 0) > 0]
        closest = [_f(r["closest_approach"]) for r in rs if _f(r["closest_approach"]) is not None]
        out[setting] = {"runs": len(rs), "with_contact": len(touched), "contacts": sum(int(_f(r["contacts"]) or 0) for r in rs),
                        "formed": len(formed), "settling_median": statistics.median(settle) if settle else None,
                        "stalled_runs": len(stalled), "closest_min": min(closest) if closest else None,
                        "closest_median": statistics.median(closest) if closest else None,
                        "active": sum(int(_f(r.get("safety_active")) or 0) for r in rs)}
    return out


def table(results: dict[str, dict], networked: bool) -> str:
    head = ("| experiment | filter | runs with a contact | contacts | closest approach min / median [m] | "
            "formed | settling median [s] | runs with stalled robots |")
    lines = [head, "|" + "---|" * 8]
    for name, by in results.items():
        for setting in sorted(by, key=lambda s: s != "False"):
            s = by[setting]
            st = "-" if s["settling_median"] is None else f"{s['settling_median']:.1f}"
            cl = "-" if s["closest_min"] is None else f"{s['closest_min']:.3f} / {s['closest_median']:.3f}"
            lines.append(f"| {name}{' (networked, default noise)' if networked else ''} | "
                         f"{'on' if setting == 'True' else 'off'} | {s['with_contact']} / {s['runs']} | {s['contacts']} | "
                         f"{cl} | {s['formed']} / {s['runs']} | {st} | {s['stalled_runs']} |")
    return "\n".join(lines)


def bars_figure(results: dict[str, dict], panels, series, title: str, path: Path, size=(13, 3.8)) -> Path:
    """One panel per (metric, title) of ``panels``, a group of bars per experiment, one bar per
    (key into results[name], colour, legend label) of ``series``, each bar's value written on it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    names = list(results)
    x = np.arange(len(names))
    width = 0.8 / len(series)
    fig, axes = plt.subplots(1, len(panels), figsize=size, layout="constrained")
    for ax, (what, label) in zip(axes, panels):
        for k, (key, colour, legend) in enumerate(series):
            at = x + (k - (len(series) - 1) / 2) * width
            vals = [results[n].get(key, {}).get(what) or 0 for n in names]
            ax.bar(at, vals, width, color=colour, label=legend)
            for xi, v in zip(at, vals):
                ax.annotate(f"{v:.0f}", (xi, v), ha="center", va="bottom", fontsize=7)
        ax.set_xticks(x, names, rotation=20)
        ax.set_title(label, fontsize=10)
        ax.grid(alpha=0.3, axis="y")
    axes[0].legend(fontsize=8, loc="lower left")
    fig.suptitle(title)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def figure(results: dict[str, dict], path: Path) -> Path:
    return bars_figure(results, (("with_contact", "runs with a contact"), ("formed", "runs that formed"),
                                 ("settling_median", "median settling time [s]")),
                       (("False", "C3", "filter off"), ("True", "C0", "filter on")),
                       "fleet sim, 20 seeds each: the bare law (robots pass through, contacts counted) and the "
                       "safety filter", path)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.safety", description=__doc__.splitlines()[0])
    ap.add_argument("--networked", action="store_true", help="fleet run in lockstep, filter on, default noise, 5 seeds")
    ap.add_argument("--out", type=Path, default=Path("sweeps") / "safety", help="sweep folders (default sweeps/safety)")
    ap.add_argument("--only", nargs="*", default=list(EXPERIMENTS), help="experiments to run")
    ap.add_argument("--figure", type=Path, default=ROOT / "docs" / "safety" / "safety-sweeps.png")
    args = ap.parse_args(argv)
    out = args.out.absolute()
    results = {name: summarise(sweep(name, out, args.networked), None if args.networked else "p.safety")
               for name in args.only}
    print(table(results, args.networked))
    if not args.networked:
        print(f"figure: {figure(results, args.figure)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
