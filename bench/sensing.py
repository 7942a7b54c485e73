"""The sensing-graph experiments (configs/sensing/) against their fixed-graph originals:
python -m bench.sensing [--seeds N] [--out docs/sensing] [--no-run].

For each: fleet sim over N seeds as one batch (strict and loose success, settling, closest
approach, time alone), the plots of seed 1 (the config's own seed), and one networked
fleet run in lockstep (5 agent processes, the tracker sending each robot only whom it sees),
summarised. Prints the Markdown table docs/sensing.md quotes.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from fleet.analysis.plots import plot
from fleet.analysis.summary import evaluate
from fleet.config_io import load_experiment, with_overrides
from fleet.sim import simulate_batch

ROOT = Path(__file__).resolve().parents[1]
CASES = [
    ("configs/paper/fig08_circle_complete.yaml", "Fig. 8, complete graph (the paper)"),
    ("configs/sensing/fig08_fov120.yaml", "Fig. 8, 120-degree field of view"),
    ("configs/sensing/fig08_fov60.yaml", "Fig. 8, 60-degree field of view"),
    ("configs/sensing/fig08_proximity.yaml", "Fig. 8, proximity 1.5 m"),
    ("configs/paper/fig12_parallel_vision.yaml", "Fig. 12, complete graph (the paper)"),
    ("configs/sensing/fig12_proximity.yaml", "Fig. 12, proximity 1 m"),
]


def _t(v):
    return "-" if v is None or not np.isfinite(v) else f"{v:.0f} s"


def seeds_row(path: Path, seeds: int) -> str:
    base = load_experiment(path)
    res = simulate_batch([with_overrides(base, "bench", seed=s) for s in range(seeds)])
    ev = [evaluate(r.exp, r.t, r.xy, r.theta) for r in res]
    strict = sum(e["passed"] for e in ev)
    loose = sum(e["settling_time_loose"] is not None for e in ev)
    st = [e["settling_time"] for e in ev if e["settling_time"] is not None]
    steps = res[0].counts["steps"] + 1
    alone = np.mean([r.counts.get("sensing_alone", 0) / (steps * r.exp.robots.n) for r in res])
    close = np.median([e["min_distance_overall"] for e in ev])
    return (f"{strict}/{seeds} | {loose}/{seeds} | {_t(np.median(st) if st else None)} | {close:.2f} m | "
            f"{alone:.0%}")


def networked(path: Path, out: Path) -> str:
    folder = Path(tempfile.mkdtemp(prefix="fleet-sensing-")) / "run"
    subprocess.run([sys.executable, "-m", "fleet", "run", str(path), "--out", str(folder), "--quiet"],
                   check=False, cwd=ROOT)
    s = json.loads((folder / "summary.json").read_text())
    plot(folder / "run.mcap", out, name=f"{path.stem}-run")
    tc = s.get("tracker_counts", {})
    sw = f", {tc['sensing_switches']} switches" if "sensing_switches" in tc else ""
    return (f"{'PASSED' if s['passed'] else 'failed'}: strict {_t(s['settling_time'])}, "
            f"loose {_t(s['settling_time_loose'])}{sw}")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--out", default=str(ROOT / "docs" / "sensing"))
    ap.add_argument("--no-run", action="store_true", help="fleet sim only")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    print("| experiment | strict | loose | median strict settling | median closest approach | robot-time alone "
          "| fleet run, seed 1 |\n|---|---|---|---|---|---|---|")
    for rel, label in CASES:
        path = ROOT / rel
        sim = out / f"{path.stem}-sim.mcap"
        subprocess.run([sys.executable, "-m", "fleet", "sim", str(path), "--out", str(sim)], check=False,
                       capture_output=True, cwd=ROOT)
        plot(sim, out, name=f"{path.stem}-sim")
        sim.unlink()
        run = "-" if args.no_run else networked(path, out)
        print(f"| {label} (`{rel}`) | {seeds_row(path, args.seeds)} | {run} |", flush=True)


if __name__ == "__main__":
    main()
