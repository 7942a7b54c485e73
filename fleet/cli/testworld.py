"""``fleet testworld CONFIG.yaml``: the ROS 2 test world for an experiment's robots, until Ctrl-C
(tracker_sim.testworld: a lab rehearses on it before the hardware)."""

from __future__ import annotations

from pathlib import Path


def main(args) -> int:
    from fleet.config import resolve
    from fleet.config_io import load_experiment
    from fleet.errors import ConfigError
    from fleet.wire.lifecycle import stop_event

    from tracker_sim.testworld.launch import TRUTH, TestWorld

    exp = resolve(load_experiment(args.config))
    if exp.world.kind != "ros2":
        raise ConfigError(f"{args.config}: world.kind is {exp.world.kind}; the test world stands in for a ros2 world")
    stop = stop_event()
    mocap = {"latency": args.mocap_latency, "dropout": args.mocap_dropout, "rate": args.mocap_rate}
    world = TestWorld(exp, Path(args.log_dir) if args.log_dir else None, mocap)
    try:
        print(f"test world up: {len(world.procs) - 1} robots and the mocap (domain {exp.world.ros2.domain_id}, "
              f"{exp.world.ros2.network}); truth on {TRUTH}; Ctrl-C stops it", flush=True)
        while not stop.wait(0.5):
            dead = [n for n, p in world.procs.items() if p.poll() is not None]
            if dead:
                print(f"test world: {', '.join(dead)} exited", flush=True)
                return 1
    finally:
        world.stop()
    return 0


def add_command(sub) -> None:
    s = sub.add_parser("testworld", help="a ROS 2 test world for a ros2 experiment (rehearse before the hardware)")
    s.add_argument("config", metavar="CONFIG.yaml", help="an experiment with world.kind ros2")
    s.add_argument("--log-dir", help="write each robot's ground truth here (JSON lines) and the processes' logs")
    s.add_argument("--mocap-latency", type=float, default=None, help="capture to delivery [s] (default 0.015)")
    s.add_argument("--mocap-dropout", type=float, default=None, help="probability a fix is lost (default 0.02)")
    s.add_argument("--mocap-rate", type=float, default=None, help="fixes a second per body (default 30)")
    s.set_defaults(func=main)
