"""python -m bench.ros2 [--n 5 20] [--duration 30]: fleet on the ROS 2 test world, real time.

For each fleet size: the test world (one rclpy process per robot + the mocap, Fast DDS on
loopback) and `fleet run` of a Fig. 8-like experiment against it (Scarab bodies, safety on).
Prints, from the run's own counts: the fix -> cmd_vel latency (a mocap fix's capture to the
cmd_vel computed from the pose that held it, p50 and p99), the fraction of robot-ticks answered
in time (the realtime tracker's missing count), the largest lag behind the wall clock, the
gated and dropped ROS 2 input, and the share of the host's CPU its hypervisor took during
the run (the summary's host line: real time needs that CPU). docs/ros2.md keeps the figures.
"""

from __future__ import annotations

import argparse
import json
import platform
import subprocess
import sys
import tempfile
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]


def experiment(n: int, duration_s: float, domain: int) -> dict:
    side = max(1.2, 0.45 * n ** 0.5)
    return {"name": f"bench-ros2-{n}", "seed": 1, "duration_s": duration_s,
            "robots": {"count": n, "radius": 0.15, "random": {"area": [-side, side, -side, side],
                                                              "min_separation": 0.5}},
            "topology": "complete", "law": {"name": "circular-vision", "kappa": 0.05, "omega0": 0.2},
            "safety": {"enabled": True}, "criterion": {"kind": "none"}, "clock": {"mode": "realtime"},
            "world": {"kind": "ros2", "ros2": {"domain_id": domain, "topics": {"truth": "/testworld/{id}/truth"}}}}


def run_one(n: int, duration_s: float, domain: int) -> dict:
    from fleet.config import resolve
    from fleet.config_io import load_experiment
    from tracker_sim.testworld.launch import TestWorld

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        cfg = tmp / "exp.yaml"
        cfg.write_text(yaml.safe_dump(experiment(n, duration_s, domain)))
        world = TestWorld(resolve(load_experiment(cfg)), tmp / "truth")
        try:
            before = world.cpu_s()
            done = subprocess.run([sys.executable, "-m", "fleet", "run", str(cfg), "--out", str(tmp / "run")],
                                  capture_output=True, text=True, timeout=duration_s + 300)
            after = world.cpu_s()
        finally:
            world.stop()
        wall = duration_s
        s = json.loads((tmp / "run" / "summary.json").read_text())
    tc = s["tracker_counts"]
    if done.returncode != 0 and not tc.get("ticks"):  # no run to measure: say why, on stderr
        print(done.stdout[-2000:], done.stderr[-2000:], file=sys.stderr)
    ticks = max(1, int(tc["ticks"]) - 1)
    dropped = sum(v for k, v in tc.items() if k.startswith("ros_") and k[4:] in
                  ("nonfinite", "quaternion", "frame", "future", "old", "implausible", "malformed"))
    world_cpu = sum(after.get(k, 0.0) - before.get(k, 0.0) for k in after)
    return {"n": n, "exit": done.returncode, "ticks": tc["ticks"],
            "tracker_ms_tick": tc.get("cpu_ms", 0) / max(1, int(tc["ticks"])),
            "world_cores": world_cpu / wall,
            "in_time_pct": 100 * (1 - tc.get("cmd_missing", 0) / (n * ticks)),
            "p50": tc.get("fix_to_cmd_ms_p50"), "p99": tc.get("fix_to_cmd_ms_p99"),
            "lag_ms": tc.get("lag_ms_max"), "fixes": tc.get("ros_fixes"), "gated": tc.get("fixes_gated"),
            "dropped": dropped, "contacts": s.get("contacts", {}).get("count"),
            "steal_pct": 100 * (s.get("host_cpu") or {}).get("steal_frac", float("nan"))}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m bench.ros2")
    p.add_argument("--n", type=int, nargs="+", default=[5, 20])
    p.add_argument("--duration", type=float, default=30.0)
    p.add_argument("--domain", type=int, default=90)
    a = p.parse_args(argv)
    print(f"# bench.ros2 on {platform.node()} ({platform.machine()}, {platform.python_version()}), "
          f"{a.duration:g} s real time per run")
    print("| n | exit | ticks | answered in time | fix -> cmd_vel p50 / p99 | largest lag | fixes fused / gated | "
          "ROS input dropped | contacts | tracker CPU a tick | test world CPU | host steal |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for k, n in enumerate(a.n):
        r = run_one(n, a.duration, a.domain + k)
        print(f"| {r['n']} | {r['exit']} | {r['ticks']} | {r['in_time_pct']:.2f} % | {r['p50']} / {r['p99']} ms | "
              f"{r['lag_ms']} ms | {r['fixes']} / {r['gated']} | {r['dropped']} | {r['contacts']} | "
              f"{r['tracker_ms_tick']:.2f} ms | {r['world_cores']:.2f} cores | {r['steal_pct']:.0f} % |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
