"""The ROS 2 world's messages as CDR bytes: the fields it reads of a PoseStamped or an
Odometry, and the Twist, TwistStamped and PoseWithCovarianceStamped it sends.

rclpy builds the whole message tree in Python each way: deserialize_message takes 39 us a
PoseStamped and 88 us an Odometry here (20 messages a tick at n = 5), and a message object
costs 20-70 us more to publish than its bytes (docs/ros2.md). Reading takes one struct call,
but only from the plain form every rmw_fastrtps publisher writes: little-endian CDR
(encapsulation 00 01 00 00), ASCII frame ids ended by their NUL, and not a byte more or less
than the type's size. Anything else gives None, and the caller falls back to rclpy's own
decoder: what is accepted or refused stays rclpy's, and a value read here is the value rclpy
reads. What is written is what rclpy's serialize_message writes, byte for byte but the
padding after a frame id, which rclpy leaves unzeroed (tests/ros2/test_ros2_cdr.py checks all
of it, on fuzzed bytes and values).
"""

from __future__ import annotations

import struct

_LE = b"\x00\x01\x00\x00"
_STAMP_LEN = struct.Struct("<iII")  # header.stamp.sec (int32), .nanosec (uint32), frame_id's length
_LEN = struct.Struct("<I")
_POSE = struct.Struct("<7d")  # position x y z, orientation x y z w
_ODOM = struct.Struct("<85d")  # pose (7), its covariance (36), twist linear, angular (6), its covariance (36)
_TWIST = struct.Struct("<6d")  # linear x y z, angular x y z
_POSE_COV = struct.Struct("<43d")  # pose (7), its covariance (36)
LIN_X, ANG_Z = 43, 48  # twist.twist.linear.x, .angular.z among the 85


def _string(data: bytes, at: int) -> tuple[str, int] | None:
    """A CDR string at body offset `at` (4-aligned): (text, the offset after it), or None
    unless it is ASCII with its one NUL at the end."""
    o = 4 + at
    if len(data) < o + 4:
        return None
    (n,) = _LEN.unpack_from(data, o)
    raw = data[o + 4:o + 4 + n]
    if n == 0 or len(raw) != n or raw[-1] != 0 or not raw[:-1].isascii() or 0 in raw[:-1]:
        return None
    return raw[:-1].decode("ascii"), at + 4 + n


def _head(data: bytes) -> tuple[int, int, str, int] | None:
    """(sec, nanosec, frame_id, body offset after frame_id) of a message that starts with a Header."""
    if len(data) < 16 or data[:4] != _LE:
        return None
    sec, nsec, _ = _STAMP_LEN.unpack_from(data, 4)
    got = _string(data, 8)
    if got is None:
        return None
    return sec, nsec, got[0], got[1]


def _align(at: int, k: int) -> int:
    return (at + k - 1) // k * k


def pose_stamped(data: bytes) -> tuple | None:
    """(sec, nanosec, frame_id, (px, py, pz), (qx, qy, qz, qw)) of a geometry_msgs/PoseStamped, or None."""
    h = _head(data)
    if h is None:
        return None
    sec, nsec, frame, at = h
    at = _align(at, 8)
    if len(data) != 4 + at + _POSE.size:
        return None
    v = _POSE.unpack_from(data, 4 + at)
    return sec, nsec, frame, v[:3], v[3:]


def odometry(data: bytes) -> tuple | None:
    """(sec, nanosec, frame_id, twist linear.x, twist angular.z) of a nav_msgs/Odometry, or None."""
    h = _head(data)
    if h is None:
        return None
    sec, nsec, frame, at = h
    child = _string(data, _align(at, 4))
    if child is None:
        return None
    at = _align(child[1], 8)
    if len(data) != 4 + at + _ODOM.size:
        return None
    v = _ODOM.unpack_from(data, 4 + at)
    return sec, nsec, frame, v[LIN_X], v[ANG_Z]


def _header_bytes(sec: int, nsec: int, frame: str) -> bytes:
    """A Header, padded for the 8-byte fields after it (frame ids are ASCII: fleet.config)."""
    raw = frame.encode("ascii") + b"\x00"
    body = _STAMP_LEN.pack(sec, nsec, len(raw)) + raw
    return _LE + body + b"\x00" * (_align(len(body), 8) - len(body))


def twist(v: float, om: float) -> bytes:
    """geometry_msgs/Twist: linear (v, 0, 0), angular (0, 0, om)."""
    return _LE + _TWIST.pack(v, 0.0, 0.0, 0.0, 0.0, om)


def twist_stamped(sec: int, nsec: int, frame: str, v: float, om: float) -> bytes:
    return _header_bytes(sec, nsec, frame) + _TWIST.pack(v, 0.0, 0.0, 0.0, 0.0, om)


def pose_with_covariance_stamped(sec: int, nsec: int, frame: str, x: float, y: float, q, cov36) -> bytes:
    """geometry_msgs/PoseWithCovarianceStamped at (x, y, 0) with orientation q (x, y, z, w)
    and the 6x6 covariance cov36, row-major."""
    return _header_bytes(sec, nsec, frame) + _POSE_COV.pack(x, y, 0.0, *q, *cov36)
