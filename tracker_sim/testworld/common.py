"""What the test world's processes share: starting rclpy confined (or not) and stopping on a signal."""

from __future__ import annotations

import math
import signal
import threading
import time


def start(name: str, domain_id: int, network: str):
    """(rclpy module, context, node) with signals left to us (stop())."""
    from tracker_sim.worlds import dds

    dds.confine(network)
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain_id, signal_handler_options=SignalHandlerOptions.NO)
    return rclpy, ctx, rclpy.create_node(name, context=ctx)


def stop_event() -> threading.Event:
    ev = threading.Event()

    def handler(_sig, _frame):
        threading.Thread(target=ev.set, daemon=True).start()
    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)
    return ev


def run_every(rclpy, ctx, node, stop: threading.Event, period_s: float, step) -> None:
    """The process's loop: every period_s, take what each of the node's subscriptions holds
    (its callback on each message, in arrival order), then step(). No executor: rclpy's, woken
    once a message and once a timer, cost each test-world process 7-16 % of a core at n = 5
    (docs/ros2.md), CPU the two cores' fleet processes need; DDS discovery and the reliable
    acknowledgements run on Fast DDS's own threads either way."""
    subs = list(node.subscriptions)
    due = time.monotonic()
    try:
        while not stop.is_set() and ctx.ok():
            for sub in subs:
                with sub.handle:
                    while (got := sub.handle.take_message(sub.msg_type, False)) is not None:
                        sub.callback(got[0])
            step()
            due += period_s
            left = due - time.monotonic()
            if left < -period_s:  # fell behind (a loaded machine): go on from now, no burst of steps
                due, left = time.monotonic(), 0.0
            stop.wait(max(0.0, left))  # the schedule itself, not a synchronisation
    finally:
        node.destroy_node()
        if ctx.ok():
            rclpy.shutdown(context=ctx)


def stamp_of(ns: int, header) -> None:
    header.stamp.sec, header.stamp.nanosec = divmod(ns, 1_000_000_000)


def ns_of(header) -> int:
    return header.stamp.sec * 1_000_000_000 + header.stamp.nanosec


def set_yaw(q, yaw: float) -> None:
    q.x, q.y, q.z, q.w = 0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)


def yaw(q) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))
