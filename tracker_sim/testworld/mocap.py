"""The test world's motion capture: one PoseStamped per rigid body, as vrpn_mocap publishes.

Sees each robot's true pose (its truth topic) and reports its marker's pose (the body pose
times the marker's mounting offset) at rate_hz, latency_s after the capture, with Gaussian noise
and dropouts, in frame 'world'. As a real mocap's frame, every body of a frame carries the one
capture time as its stamp, and its pose at that instant: the truth interpolated between the two
samples around it, or carried on from the newest two (the robots publish truth at 25 Hz, so
up to 25 ms ahead while a robot runs; a held command makes that exact up to the arc's chord).
A body whose truth has gone quiet (its robot is gone) is carried on for STALE_S, then not
reported. std_msgs/String "NAME SECONDS" on
/testworld/mocap/silence hides one body for that long (a fault test's occlusion).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections import deque

import numpy as np

from tracker_sim.testworld.common import ns_of, run_every, set_yaw, stamp_of, start, stop_event, yaw

SILENCE_TOPIC = "/testworld/mocap/silence"
STALE_S = 0.25  # a body whose truth is older than this is not seen


def pose_at(history, t_ns: int) -> tuple[float, float, float]:
    """A body's pose at t_ns from its truth samples [(ns, x, y, theta)], oldest first: linear
    between the two around t_ns (the heading along the shorter way), carried on from the newest
    two past the newest, the oldest before the oldest."""
    if len(history) == 1 or t_ns <= history[0][0]:
        return history[0][1:]
    k = len(history) - 1
    while k > 1 and history[k - 1][0] >= t_ns:
        k -= 1
    (t0, x0, y0, th0), (t1, x1, y1, th1) = history[k - 1], history[k]
    if t1 <= t0:
        return x1, y1, th1
    f = (t_ns - t0) / (t1 - t0)
    dth = math.remainder(th1 - th0, math.tau)
    return x0 + f * (x1 - x0), y0 + f * (y1 - y0), math.remainder(th0 + f * dth, math.tau)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m tracker_sim.testworld.mocap")
    p.add_argument("--body", action="append", default=[], metavar="NAME=TRUTH=POSE=DX,DY,DYAW_DEG",
                   help="a rigid body: its name, the truth topic it follows, its pose topic, its marker offset")
    p.add_argument("--rate", type=float, default=30.0)
    p.add_argument("--latency", type=float, default=0.015)
    p.add_argument("--sigma-xy", type=float, default=0.002)
    p.add_argument("--sigma-theta-deg", type=float, default=0.5)
    p.add_argument("--dropout", type=float, default=0.02)
    p.add_argument("--frame", default="world")
    p.add_argument("--clock-offset", type=float, default=0.0,
                   help="[s] the mocap host's clock ahead of this one (< 0: behind): added to every stamp")
    p.add_argument("--up", choices=("z", "y"), default="z",
                   help="the mocap's up axis: y streams as Motive does by default (the floor is x-z)")
    p.add_argument("--height", type=float, default=0.1, help="[m] the marker's height above the floor")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--domain-id", type=int, default=0)
    p.add_argument("--network", choices=("loopback", "system"), default="loopback")
    a = p.parse_args(argv)
    stop = stop_event()
    rclpy, ctx, node = start("testworld_mocap", a.domain_id, a.network)
    from geometry_msgs.msg import PoseStamped
    from rclpy.qos import qos_profile_sensor_data
    from std_msgs.msg import String

    rng = np.random.default_rng(a.seed)
    bodies = []
    for spec in a.body:
        name, truth, pose, off = spec.split("=")
        dx, dy, dyaw = (float(v) for v in off.split(","))
        b = {"name": name, "history": deque(maxlen=64), "pub": node.create_publisher(PoseStamped, pose,
                                                                                      qos_profile_sensor_data),
             "offset": (dx, dy, math.radians(dyaw)), "silent_until": -math.inf}
        node.create_subscription(PoseStamped, truth, lambda m, b=b: b["history"].append(
            (ns_of(m.header), m.pose.position.x, m.pose.position.y, yaw(m.pose.orientation))), qos_profile_sensor_data)
        bodies.append(b)
    by_name = {b["name"]: b for b in bodies}

    def on_silence(m):
        try:
            name, seconds = m.data.split()
            by_name[name]["silent_until"] = time.monotonic() + float(seconds)
        except (ValueError, KeyError):
            pass
    node.create_subscription(String, SILENCE_TOPIC, on_silence, 10)

    def frame():
        now_ns = time.time_ns()
        capture = now_ns - int(a.latency * 1e9)
        mono = time.monotonic()
        for b in bodies:
            h = b["history"]
            if not h or now_ns - h[-1][0] > STALE_S * 1e9 or mono < b["silent_until"] or rng.random() < a.dropout:
                continue
            x, y, th = pose_at(h, capture)
            dx, dy, dyaw = b["offset"]
            c, s = math.cos(th), math.sin(th)
            mx = x + c * dx - s * dy + a.sigma_xy * rng.normal()
            my = y + s * dx + c * dy + a.sigma_xy * rng.normal()
            mth = th + dyaw + math.radians(a.sigma_theta_deg) * rng.normal()
            m = PoseStamped()
            stamp_of(capture + int(a.clock_offset * 1e9), m.header)
            m.header.frame_id = a.frame
            if a.up == "z":
                m.pose.position.x, m.pose.position.y, m.pose.position.z = mx, my, a.height
                set_yaw(m.pose.orientation, mth)
            else:  # Y-up: the floor's (x, y) is the mocap's (x, -z); the body is turned -90 deg about x
                m.pose.position.x, m.pose.position.y, m.pose.position.z = mx, a.height, -my
                x1, w1, z2, w2 = -math.sin(math.pi / 4), math.cos(math.pi / 4), math.sin(mth / 2), math.cos(mth / 2)
                q = m.pose.orientation
                q.x, q.y, q.z, q.w = x1 * w2, -x1 * z2, w1 * z2, w1 * w2
            b["pub"].publish(m)

    print("ready", flush=True)
    run_every(rclpy, ctx, node, stop, 1.0 / a.rate, frame)
    return 0


if __name__ == "__main__":
    sys.exit(main())
