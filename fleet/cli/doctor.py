"""``fleet doctor CONFIG.yaml``: before a ROS 2 world's first run, what fleet would find on the
lab's graph. Joins it for a few seconds without publishing anything, prints a table per robot
(its cmd_vel's readers and any other publisher; its odometry and mocap topics' publishers, rate,
frame, clock offset, marker height and tilt), the rigid bodies no robot maps to, and one line a
problem naming robot, topic and cause: the lines with which ``fleet run`` would refuse to start.
Exit 0 when the run can start, 1 when it cannot, 2 for a config that is not a ros2 world."""

from __future__ import annotations


def main(args) -> int:
    from fleet.config import resolve
    from fleet.config_io import load_experiment
    from fleet.errors import ConfigError
    from fleet.wire.lifecycle import stop_event

    exp = resolve(load_experiment(args.config))
    if exp.world.kind != "ros2":
        raise ConfigError(f"{args.config}: world.kind is {exp.world.kind}; fleet doctor examines a ros2 world")
    if (bad := exp.world.ros2.bad_topic(exp.robots.id_list())) is not None:
        raise ConfigError(f"{args.config}: world.ros2: {bad}")
    from tracker_sim.worlds.ros2_doctor import examine

    cfg = exp.world.ros2
    print(f"fleet doctor: {len(exp.robots.id_list())} robots on ROS domain {cfg.domain_id} ({cfg.network}); "
          f"looking for {args.wait:g} s (publishing nothing) ...", flush=True)
    up = examine(exp, args.wait, stop_event())
    for line in up.lines():
        print(line)
    if up.problems:
        for line in up.problems:
            print(f"PROBLEM    {line}")
        print(f"fleet doctor: {len(up.problems)} problem{'s' if len(up.problems) > 1 else ''}: `fleet run` would "
              f"not start (looked {up.waited_s:.1f} s)")
        return 1
    print(f"fleet doctor: every robot ready: `fleet run {args.config}` can start (looked {up.waited_s:.1f} s)")
    return 0


def add_command(sub) -> None:
    s = sub.add_parser("doctor", help="check a ros2 experiment's topics against the lab's graph (nothing moves)")
    s.add_argument("config", metavar="CONFIG.yaml", help="an experiment with world.kind ros2")
    s.add_argument("--wait", type=float, default=3.0, help="look at the graph this long at least [s] (default 3)")
    s.set_defaults(func=main)
