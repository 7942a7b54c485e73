"""The fields the ROS 2 world reads of a PoseStamped or an Odometry, straight from CDR bytes.

rclpy's deserialize_message builds the whole message tree in Python: 45 us a PoseStamped and
115 us an Odometry here, 20 messages a tick at n = 5 (docs/ros2.md). These read the same
numbers with one struct call, but only from the plain form every rmw_fastrtps publisher
writes: little-endian CDR (encapsulation 00 01 00 00), ASCII frame ids ended by their NUL,
and not a byte more or less than the type's size. Anything else gives None, and the caller
falls back to rclpy's own decoder: what is accepted or refused stays rclpy's, and a value
read here is the value rclpy reads (tests/ros2/test_ros2_cdr.py checks both on fuzzed bytes).
"""

from __future__ import annotations

import struct

_LE = b"\x00\x01\x00\x00"
_STAMP_LEN = struct.Struct("<iII")  # header.stamp.sec (int32), .nanosec (uint32), frame_id's length
_LEN = struct.Struct("<I")
_POSE = struct.Struct("<7d")  # position x y z, orientation x y z w
_ODOM = struct.Struct("<85d")  # pose (7), its covariance (36), twist linear, angular (6), its covariance (36)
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
