"""fleet sweep throughput: python -m bench.sweep_engine [--points N] [--workers W].

The same grid (Fig. 8, law (19), n = 5, 60 s: kappa x seeds) run four ways, fresh each time:
one point at a time in this process (no batching), batched in this process, and on local
Dask clusters of W worker processes (batched chunks). Prints runs per second and the
agent-steps per second they amount to. The cluster rows include the cluster's start.
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from pathlib import Path

from fleet.sweep import engine
from fleet.sweep.spec import load_sweep

ROOT = Path(__file__).resolve().parents[1]


def grid(folder: Path, points: int) -> Path:
    seeds = max(1, points // 4)
    p = folder / "bench.yaml"
    p.write_text(f"name: bench\nbase: {ROOT / 'configs/paper/fig08_circle_complete.yaml'}\nset: {{duration_s: 60}}\n"
                 f"axes:\n  kappa: [0.02, 0.05, 0.1, 0.2]\n  seed: {{count: {seeds}}}\n")
    return p


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--points", type=int, default=128)
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    args = ap.parse_args(argv)
    tmp = Path(tempfile.mkdtemp(prefix="fleet-bench-sweep-"))
    spec, points = load_sweep(grid(tmp, args.points))
    steps = int(round(60.0 / 0.05)) * 5  # agent-steps of one run

    def timed(label, **kw):
        out = tmp / label.replace(" ", "_")
        t0 = time.perf_counter()
        rep = engine.run(spec, points, out, quiet=True, **kw)
        wall = time.perf_counter() - t0
        assert rep["ran"] == len(points) and not rep.get("errors")
        shutil.rmtree(out)
        rate = len(points) / wall
        print(f"| {label} | {len(points)} | {wall:.1f} | {rate:.1f} | {rate * steps / 1e3:.0f}k |", flush=True)

    print("| how | runs | wall [s] | runs/s | agent-steps/s |\n|---|---|---|---|---|")
    one = engine.chunks
    engine.chunks = lambda pts, workers, networked: [[p] for p in pts]  # no batching
    try:
        timed("one process, one run at a time", in_process=True)
    finally:
        engine.chunks = one
    timed("one process, batched", in_process=True)
    for w in args.workers:
        timed(f"local Dask cluster, {w} worker processes", workers=w)
    shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
