"""The steering filter's sweeps: the bare law, the brake-only filter of before and the steering filter.

    python -m bench.steering                # fleet sim, 20 seeds x 3 filters x 7 experiments (~20 min, 2 cores)
    python -m bench.steering --networked    # dense20 in fleet run (lockstep, default noise), 5 seeds

Runs ``fleet sweep`` on configs/sweeps/steering/<experiment>.yaml (the four paper experiments
and the dense starts n = 10 in 2 x 2 m, 20 in 2.5 x 2.5 m, 30 in 3 x 3 m, each on a circle that
holds them), prints one markdown table and draws docs/safety/steering-sweeps.png. Rows stay
in --out (default sweeps/steering): a rerun adds only what is missing. Exit 1 if a filtered run
touched, a filtered run ended with every robot standing, or the steering filter formed the
circle in more than 2 seeds fewer than the bare law.
"""

from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path

from bench.safety import _f, bars_figure, sweep as safety_sweep

ROOT = Path(__file__).resolve().parent.parent
SWEEPS = ROOT / "configs" / "sweeps" / "steering"
EXPERIMENTS = ("fig08", "fig10", "fig11", "fig12", "dense10", "dense20", "dense30")
FILTERS = ("bare", "brake", "steer")


def _filter(cell: str) -> str:
    doc = json.loads(cell.replace("'", '"').replace("False", "false").replace("True", "true"))
    if not doc.get("enabled", False):
        return "bare"
    return "steer" if doc.get("steer", True) else "brake"


def sweep(name: str, out: Path, networked: bool) -> list[dict]:
    return safety_sweep(name, out, networked, SWEEPS)


def summarise(rows: list[dict], n: int) -> dict:
    by: dict[str, list[dict]] = {}
    for r in rows:
        if not r.get("error"):
            by.setdefault(_filter(r["p.filter"]) if "p.filter" in r else "steer", []).append(r)
    out = {}
    for mode, rs in by.items():
        formed = [r for r in rs if r["formation_passed"] == "True"]
        settle = [_f(r["settling_time"]) for r in formed if _f(r["settling_time"]) is not None]
        dl = [int(_f(r.get("deadlocks")) or 0) for r in rs]
        longest = [_f(r.get("deadlock_longest_s")) or 0.0 for r in rs]
        out[mode] = {"runs": len(rs), "with_contact": sum((_f(r["contacts"]) or 0) > 0 for r in rs),
                     "formed": len(formed), "settling_median": statistics.median(settle) if settle else None,
                     "all_stalled": sum(int(_f(r.get("stalled_at_end")) or 0) >= n for r in rs),
                     "stalled_at_end": sum(int(_f(r.get("stalled_at_end")) or 0) for r in rs),
                     "with_deadlock": sum(d > 0 for d in dl), "deadlocks": sum(dl),
                     "deadlock_longest": max(longest, default=0.0),
                     "deadlock_s": sum(_f(r.get("deadlock_s")) or 0.0 for r in rs)}
    return out


def table(results: dict[str, dict], sizes: dict[str, int]) -> str:
    lines = ["| experiment | filter | runs with a contact | formed | settling median [s] | runs ending all stalled | "
             "robots standing at the end | runs with a deadlock | deadlocks (longest, robot-s in all) |",
             "|" + "---|" * 9]
    for name, by in results.items():
        for mode in FILTERS:
            s = by.get(mode)
            if s is None:
                continue
            st = "-" if s["settling_median"] is None else f"{s['settling_median']:.1f}"
            dl = ("-" if mode == "bare" else
                  f"{s['deadlocks']} ({s['deadlock_longest']:.1f} s, {s['deadlock_s']:.0f})" if s["deadlocks"] else "0")
            lines.append(f"| {name} (n = {sizes[name]}) | {mode} | {s['with_contact']} / {s['runs']} | "
                         f"{s['formed']} / {s['runs']} | {st} | {s['all_stalled']} | {s['stalled_at_end']} | "
                         f"{'-' if mode == 'bare' else s['with_deadlock']} | {dl} |")
    return "\n".join(lines)


def figure(results: dict[str, dict], path: Path) -> Path:
    labels = {"bare": "bare law (contacts allowed)", "brake": "brake-only filter (before)", "steer": "steering filter"}
    colours = {"bare": "C3", "brake": "C7", "steer": "C0"}
    return bars_figure(results, (("formed", "runs that formed (of 20)"), ("with_contact", "runs with a contact"),
                                 ("all_stalled", "runs ending with every robot standing")),
                       [(mode, colours[mode], labels[mode]) for mode in FILTERS],
                       "fleet sim, 20 seeds each, bodies 0.15 m: the bare law, the brake-only filter and the "
                       "steering filter", path, size=(14, 3.8))


def main(argv=None) -> int:
    from fleet.config_io import load_experiment

    ap = argparse.ArgumentParser(prog="python -m bench.steering", description=__doc__.splitlines()[0])
    ap.add_argument("--networked", action="store_true", help="dense20 with fleet run in lockstep, default noise, 5 seeds")
    ap.add_argument("--out", type=Path, default=Path("sweeps") / "steering", help="sweep folders")
    ap.add_argument("--only", nargs="*", default=None, help="experiments to run")
    ap.add_argument("--figure", type=Path, default=ROOT / "docs" / "safety" / "steering-sweeps.png")
    args = ap.parse_args(argv)
    names = args.only or (["dense20"] if args.networked else list(EXPERIMENTS))
    out = args.out.absolute()
    sizes = {}
    results = {}
    for name in names:
        base = SWEEPS / f"{name}{'_networked' if args.networked else ''}.yaml"
        import yaml

        sizes[name] = load_experiment((base.parent / yaml.safe_load(base.read_text())["base"]).resolve()).robots.n
        results[name] = summarise(sweep(name, out, args.networked), sizes[name])
    print(table(results, sizes))
    if not args.networked:
        print(f"figure: {figure(results, args.figure)}")
    bad = []
    for name, by in results.items():
        for mode in ("brake", "steer") if not args.networked else ("steer",):
            s = by.get(mode, {})
            if mode == "steer" and (s.get("with_contact") or s.get("all_stalled")):
                bad.append(f"{name} {mode}: {s.get('with_contact')} runs with a contact, {s.get('all_stalled')} all stalled")
        if not args.networked and by.get("steer", {}).get("formed", 0) < by.get("bare", {}).get("formed", 0) - 2:
            bad.append(f"{name}: the steering filter formed {by['steer']['formed']}, the bare law {by['bare']['formed']}")
    for b in bad:
        print("NOT MET:", b)
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
