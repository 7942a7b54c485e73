"""What the test world's processes share: starting rclpy confined (or not) and stopping on a signal."""

from __future__ import annotations

import math
import signal
import threading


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


def spin(rclpy, ctx, node, stop: threading.Event) -> None:
    from rclpy.executors import SingleThreadedExecutor

    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    try:
        while not stop.is_set() and ctx.ok():
            ex.spin_once(timeout_sec=0.05)
    finally:
        ex.shutdown(timeout_sec=1.0)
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
