"""Region-of-attraction sweeps over seeds with fleet sim: python -m bench.sweep [--seeds N].

All seeds of an experiment run as one batch (fleet.sim.simulate_batch).

Prints, per paper experiment, how many seeds reach the formation by the strict criterion,
settling-time quantiles, which ring polygons {n/d} occur, and the closest approach.
"""

from __future__ import annotations

import argparse
from collections import Counter
from pathlib import Path

import numpy as np

from fleet.analysis import metrics as M
from fleet.config_io import load_experiment, with_overrides
from fleet.sim import simulate_batch
from fleet.analysis.summary import evaluate

ROOT = Path(__file__).resolve().parents[1]


def sweep(config: Path, seeds: int, **over):
    exp0 = load_experiment(config)
    times, polys, mins, passed, mono = [], Counter(), [], 0, 0
    exps = [with_overrides(exp0, seed=seed, **over) for seed in range(seeds)]
    for exp, r in zip(exps, simulate_batch(exps)):  # every seed in one array program
        s = evaluate(r.exp, r.t, r.xy, r.theta)
        passed += bool(s["passed"])
        mono += bool(s.get("potential_monotone"))
        if s["settling_time"] is not None:
            times.append(s["settling_time"])
        mins.append(s["min_distance_overall"])
        if exp.topology.kind == "ring":
            fit = M.circle_fit(r.xy[-1], r.theta[-1], exp.robots.speed, exp.law.omega0)
            d, dev = M.ring_polygon(fit.phases, exp.law.omega0)
            polys[f"{{{exp.robots.n}/{d}}}" if dev < 0.1 else "none"] += 1
    q = np.percentile(times, [10, 50, 90]) if times else [np.nan] * 3
    return passed, q, polys, min(mins), float(np.median(mins)), mono


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--seeds", type=int, default=20)
    args = p.parse_args()
    print(f"{'experiment':40s} {'passed':>8s} {'t10':>6s} {'t50':>6s} {'t90':>6s} {'min d':>6s} {'med d':>6s} "
          f"{'f mono':>6s}  polygons")
    for cfg in sorted((ROOT / "configs" / "paper").glob("*.yaml")):
        passed, q, polys, dmin, dmed, mono = sweep(cfg, args.seeds)
        print(f"{cfg.stem:40s} {passed:>5d}/{args.seeds:<2d} {q[0]:6.1f} {q[1]:6.1f} {q[2]:6.1f} {dmin:6.2f} "
              f"{dmed:6.2f} {mono:>6d}  {dict(polys) if polys else ''}")


if __name__ == "__main__":
    main()
