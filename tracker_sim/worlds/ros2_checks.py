"""What a ROS 2 world accepts from the lab (pure: numbers in, a fix or a reason out).

Every message that reaches the EKF passes here first; one that does not is dropped and
counted under its reason, never fused: a non-finite field, a zero or non-unit quaternion, a
body tilted off the floor (a mocap streaming Y-up), a stamp from the future (judged against
the message's receipt, so a tracker that was busy never makes it look older) or older than the
EKF's history, a frame other than the mocap's.
"""

from __future__ import annotations

import math

QUATERNION_TOL = 1e-2  # |q| may differ from 1 by this (drivers normalise to float precision)
MAX_TILT_DEG = 30.0  # a ground robot's body z this far from the mocap's z: the mocap's up axis is not z


def yaw_of(qx: float, qy: float, qz: float, qw: float) -> float:
    """The rotation's heading about z [rad] (ZYX yaw), for a robot on the floor."""
    return math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))


def quaternion_of_yaw(yaw: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation by yaw about z."""
    return 0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0)


def body_from_marker(x: float, y: float, yaw: float, offset) -> tuple[float, float, float]:
    """The body's pose from its marker's: the marker sits at offset (dx, dy [m], dyaw [deg]) in
    the body frame, so marker = body * offset and body = marker * offset^-1."""
    dx, dy, dyaw_deg = offset
    th = yaw - math.radians(dyaw_deg)
    c, s = math.cos(th), math.sin(th)
    return x - (c * dx - s * dy), y - (s * dx + c * dy), math.atan2(math.sin(th), math.cos(th))


def marker_from_body(x: float, y: float, yaw: float, offset) -> tuple[float, float, float]:
    """The inverse of body_from_marker (the test world's mocap sees the marker)."""
    dx, dy, dyaw_deg = offset
    c, s = math.cos(yaw), math.sin(yaw)
    th = yaw + math.radians(dyaw_deg)
    return x + c * dx - s * dy, y + s * dx + c * dy, math.atan2(math.sin(th), math.cos(th))


def tilt_deg(qx: float, qy: float, qz: float, qw: float) -> float:
    """The angle between the body's z axis and the frame's z axis [deg] (0 for a robot on the
    floor of a Z-up mocap; 90 for one seen by a Y-up mocap)."""
    n2 = qx * qx + qy * qy + qz * qz + qw * qw
    c = 1.0 - 2.0 * (qx * qx + qy * qy) / n2 if n2 > 0 else 1.0
    return math.degrees(math.acos(min(1.0, max(-1.0, c))))


def stamp_reason(stamp_ns: int, now_ns: int, max_age_s: float, future_s: float,
                 received_ns: int | None = None) -> str | None:
    """'future' if the stamp is more than future_s ahead of the message's receipt (received_ns,
    else now_ns); 'old' if it is more than max_age_s behind now_ns (the EKF's history); None."""
    if stamp_ns - (now_ns if received_ns is None else received_ns) > future_s * 1e9:
        return "future"
    if now_ns - stamp_ns > max_age_s * 1e9:
        return "old"
    return None


def check_fix(p, q, frame: str, stamp_ns: int, now_ns: int, want_frame: str, max_age_s: float,
              future_s: float, offset=(0.0, 0.0, 0.0), received_ns: int | None = None,
              max_tilt_deg: float = MAX_TILT_DEG):
    """A PoseStamped's numbers to the body's (x, y, theta), or the reason it is dropped:
    'nonfinite', 'quaternion', 'tilted', 'frame', 'future', 'old'."""
    if not all(math.isfinite(v) for v in (*p, *q)):
        return "nonfinite"
    norm = math.sqrt(sum(v * v for v in q))
    if abs(norm - 1.0) > QUATERNION_TOL:
        return "quaternion"
    if tilt_deg(*q) > max_tilt_deg:
        return "tilted"
    if frame != want_frame:
        return "frame"
    why = stamp_reason(stamp_ns, now_ns, max_age_s, future_s, received_ns)
    if why is not None:
        return why
    return body_from_marker(p[0], p[1], yaw_of(*(v / norm for v in q)), offset)


def check_odometry(v: float, omega: float, stamp_ns: int, now_ns: int, max_age_s: float, future_s: float,
                   speed_bound: float, received_ns: int | None = None):
    """An Odometry's twist (v, omega) in the body frame, or the reason it is dropped
    ('nonfinite', 'future', 'old', 'implausible': faster than any base of this fleet could be)."""
    if not (math.isfinite(v) and math.isfinite(omega)):
        return "nonfinite"
    why = stamp_reason(stamp_ns, now_ns, max_age_s, future_s, received_ns)
    if why is not None:
        return why
    if abs(v) > speed_bound or abs(omega) > 100.0 * speed_bound + 100.0:
        return "implausible"
    return float(v), float(omega)
