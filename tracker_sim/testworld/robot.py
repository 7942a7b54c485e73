"""One robot of the test world: a unicycle base as ROS 2 sees one.

Takes Twist or TwistStamped on its cmd_vel (linear.x, angular.z, saturated to its limits) and
stops when the newest is older than cmd_timeout_s, as Kobuki and TurtleBot bases do. Integrates
exact arcs at 25 Hz, publishes wheel odometry (nav_msgs/Odometry: the twist from noisy
wheel speeds, with slip events where one wheel's encoder reads off, and the pose integrated
from it) and its ground truth (PoseStamped in 'world'), both at 25 Hz. --log writes the truth
as JSON lines (tests judge stops on it). SIGUSR1 restarts its driver: the cmd_vel subscription
goes, and comes back --restart-s later (a lab's base whose driver was restarted).
"""

from __future__ import annotations

import argparse
import json
import math
import signal
import sys
import time

import numpy as np

from tracker_sim.testworld.common import run_every, set_yaw, stamp_of, start, stop_event

STEP_S = 0.04  # exact arcs: the step's length costs no accuracy; a command acts within 40 ms
PUBLISH_EVERY = 1  # steps: 25 Hz odometry and truth (a Kobuki publishes odometry at 20-50 Hz)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m tracker_sim.testworld.robot")
    p.add_argument("--name", required=True)
    p.add_argument("--pose", type=float, nargs=3, metavar=("X", "Y", "THETA"), default=(0.0, 0.0, 0.0))
    p.add_argument("--cmd", required=True)
    p.add_argument("--cmd-type", choices=("Twist", "TwistStamped"), default="Twist")
    p.add_argument("--odom", required=True)
    p.add_argument("--truth", required=True)
    p.add_argument("--speed", type=float, default=0.2)
    p.add_argument("--omega-max", type=float, default=1.5)
    p.add_argument("--cmd-timeout", type=float, default=0.5)
    p.add_argument("--wheel-base", type=float, default=0.21)
    p.add_argument("--sigma-wheel", type=float, default=0.005)
    p.add_argument("--slip-rate", type=float, default=0.05)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--domain-id", type=int, default=0)
    p.add_argument("--network", choices=("loopback", "system"), default="loopback")
    p.add_argument("--restart-s", type=float, default=2.0, help="[s] a driver restart (SIGUSR1) lasts this long")
    p.add_argument("--log")
    p.add_argument("--frame", default="world", help="the frame of the ground truth (the mocap's)")
    a = p.parse_args(argv)
    stop = stop_event()
    rclpy, ctx, node = start(f"testworld_{a.name}", a.domain_id, a.network)
    from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
    from nav_msgs.msg import Odometry
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data

    rng = np.random.default_rng(a.seed)
    x, y, th = a.pose
    ox, oy, oth = a.pose  # the odometry's own dead-reckoned pose
    cmd = {"v": 0.0, "w": 0.0, "at": -math.inf}
    state = {"x": x, "y": y, "th": th, "ox": ox, "oy": oy, "oth": oth, "k": 0, "slip_until": -1.0, "slip": (1.0, 1.0),
             "last": time.monotonic(), "v": 0.0, "w": 0.0}

    def on_cmd(m):
        tw = m.twist if a.cmd_type == "TwistStamped" else m
        v, w = tw.linear.x, tw.angular.z
        if math.isfinite(v) and math.isfinite(w):  # a base ignores garbage
            cmd.update(v=min(max(v, -a.speed), a.speed), w=min(max(w, -a.omega_max), a.omega_max), at=time.monotonic())
            if v == 0.0 and w == 0.0:  # when a stop arrived (a starved tick may see its timeout first)
                cmd["zero_ns"] = time.time_ns()

    reliable = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
    cmd_msg = TwistStamped if a.cmd_type == "TwistStamped" else Twist
    driver = {"sub": node.create_subscription(cmd_msg, a.cmd, on_cmd, reliable), "back_at": None, "asked": False}
    signal.signal(signal.SIGUSR1, lambda *_: driver.update(asked=True))

    def restart_driver(now: float) -> None:
        """The driver restarts: its cmd_vel reader leaves the graph, and rejoins restart_s later."""
        if driver["asked"] and driver["sub"] is not None:
            node.destroy_subscription(driver["sub"])
            driver.update(sub=None, asked=False, back_at=now + a.restart_s)
        elif driver["sub"] is None and now >= driver["back_at"]:
            driver["sub"] = node.create_subscription(cmd_msg, a.cmd, on_cmd, reliable)
    odom_pub = node.create_publisher(Odometry, a.odom, qos_profile_sensor_data)
    truth_pub = node.create_publisher(PoseStamped, a.truth, qos_profile_sensor_data)
    log = open(a.log, "a", buffering=1) if a.log else None

    def arc(x0, y0, t0, v, w, h):
        if abs(w) < 1e-9:
            return x0 + v * h * math.cos(t0), y0 + v * h * math.sin(t0), t0
        t1 = t0 + w * h
        return x0 + v / w * (math.sin(t1) - math.sin(t0)), y0 - v / w * (math.cos(t1) - math.cos(t0)), t1

    def tick():
        now = time.monotonic()
        restart_driver(now)
        h = min(now - state["last"], 0.1)
        state["last"] = now
        fresh = now - cmd["at"] <= a.cmd_timeout
        v, w = (cmd["v"], cmd["w"]) if fresh else (0.0, 0.0)
        state["v"], state["w"] = v, w
        state["x"], state["y"], state["th"] = arc(state["x"], state["y"], state["th"], v, w, h)
        # wheel encoders: true wheel speeds, a slipping wheel reads off, plus noise
        if now > state["slip_until"] and rng.random() < a.slip_rate * h:
            state["slip_until"] = now + 0.5
            f = 1.0 + rng.uniform(-0.3, 0.3)
            state["slip"] = (f, 1.0) if rng.random() < 0.5 else (1.0, f)
        sl, sr = state["slip"] if now < state["slip_until"] else (1.0, 1.0)
        left = (v - w * a.wheel_base / 2) * sl + a.sigma_wheel * rng.normal()
        right = (v + w * a.wheel_base / 2) * sr + a.sigma_wheel * rng.normal()
        mv, mw = (left + right) / 2, (right - left) / a.wheel_base
        state["ox"], state["oy"], state["oth"] = arc(state["ox"], state["oy"], state["oth"], mv, mw, h)
        state["k"] += 1
        if state["k"] % PUBLISH_EVERY:
            return
        ns = time.time_ns()
        o = Odometry()
        stamp_of(ns, o.header)
        o.header.frame_id, o.child_frame_id = "odom", f"{a.name}/base_link"
        o.pose.pose.position.x, o.pose.pose.position.y = state["ox"], state["oy"]
        set_yaw(o.pose.pose.orientation, state["oth"])
        o.twist.twist.linear.x, o.twist.twist.angular.z = mv, mw
        odom_pub.publish(o)
        t = PoseStamped()
        stamp_of(ns, t.header)
        t.header.frame_id = a.frame  # the mocap's frame (world.ros2.frame_id): the truth is judged in it
        t.pose.position.x, t.pose.position.y = state["x"], state["y"]
        set_yaw(t.pose.orientation, state["th"])
        truth_pub.publish(t)
        if log is not None:
            log.write(json.dumps({"wall_ns": ns, "x": state["x"], "y": state["y"], "theta": state["th"],
                                  "v": v, "omega": w, "timed_out": not fresh,
                                  "zero_ns": cmd.get("zero_ns")}) + "\n")

    print("ready", flush=True)
    try:
        run_every(rclpy, ctx, node, stop, STEP_S, tick)
    finally:
        if log is not None:
            log.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
