"""Keys against views, measured: python -m bench.transport [--ticks N].

For every experiment in configs/ that can run on both transports (sensing needs views, so
those are left out; the safety filter's proximity sensor needs views, so it is switched off
here), one lockstep run on each, noise on, the first N ticks: the tick rate each achieves and
the messages the router delivers a tick (keys: a pose and a position per neighbour for each
robot; views: one message a robot). Then the same for complete graphs and rings of growing
size. The rule `tracker.transport: auto` follows is fleet.config.Experiment.transport().
"""

from __future__ import annotations

import argparse
from pathlib import Path

import yaml

from bench.common import config
from bench.perf import fleet_run
from bench.run import table
from fleet.config_io import parse_experiment

ROOT = Path(__file__).resolve().parents[1]


def measure(cfg: dict) -> tuple[float, float]:
    rates = []
    for transport in ("keys", "view"):
        c = {**cfg, "tracker": {**cfg.get("tracker", {}), "transport": transport}}
        r = fleet_run(c)
        rates.append(r.get("rate", float("nan")))
    return rates[0], rates[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=201)
    args = ap.parse_args()
    rows = []
    for path in sorted((ROOT / "configs").rglob("*.yaml")):
        raw = yaml.safe_load(path.read_text())
        if "sweep" in path.parts or "sweeps" in path.parts or not isinstance(raw, dict) or "sensing" in raw:
            continue
        exp = parse_experiment(raw)
        hz = exp.tracker.pose_hz
        cfg = {**raw, "duration_s": (args.ticks - 1) / hz, "clock": {"mode": "lockstep"},
               "safety": {**raw.get("safety", {}), "enabled": False}, "criterion": {"kind": "none", "allow_contact": True},
               "robots": {**raw.get("robots", {}), "on_contact": "pass"}}
        e = parse_experiment({**cfg, "tracker": {**cfg.get("tracker", {}), "transport": "auto"}})
        n, deg = len(e.robots.id_list()), int(e.graph().adjacency().sum())
        keys, view = measure(cfg)
        rows.append((path.relative_to(ROOT).as_posix(), f"{n}, {e.topology.kind}", n + deg, n, f"{keys:.0f}",
                     f"{view:.0f}", f"{view / keys:.2f}", e.transport()))
        print("  " + " | ".join(map(str, rows[-1])), flush=True)
    for graph in ("ring", "complete"):
        for n in (5, 10, 20, 50):
            cfg = config(n, graph, "lockstep", 20.0, True, ticks=args.ticks)
            e = parse_experiment({**cfg, "tracker": {**cfg["tracker"], "transport": "auto"}})
            deg = int(e.graph().adjacency().sum())
            keys, view = measure(cfg)
            rows.append((f"{graph} n = {n}", f"{n}, {graph}", n + deg, n, f"{keys:.0f}", f"{view:.0f}",
                         f"{view / keys:.2f}", e.transport()))
            print("  " + " | ".join(map(str, rows[-1])), flush=True)
    table(f"keys against views, lockstep, noise on, {args.ticks} ticks (fleet run on loopback)",
          ["config", "robots, graph", "deliveries/tick keys", "views", "ticks/s keys", "ticks/s views",
           "views/keys", "auto picks"], rows)


if __name__ == "__main__":
    main()
