"""The ROS 2 world's direct CDR reads give rclpy's numbers and never accept what rclpy refuses;
what it writes is what rclpy writes.

Messages are built and serialized by rclpy itself; the fuzz flips, cuts and extends their
bytes. Whenever the direct read returns something, rclpy's deserialize_message must accept the
same bytes and hold the very same values (bit for bit, NaN included); when it returns None the
world asks rclpy, so what is refused is rclpy's decision alone.
"""

import math
import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from rclpy.serialization import deserialize_message, serialize_message

from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from tracker_sim.worlds import ros2_cdr

pytestmark = pytest.mark.untimed  # bytes only: no ROS 2 world runs

floats = st.floats(allow_nan=True, allow_infinity=True, width=64)
frames = st.one_of(st.sampled_from(["world", "odom", "map", "", "base_link", "vrpn/scarab_a"]),
                   st.text(max_size=12))
stamps = st.tuples(st.integers(-2**31, 2**31 - 1), st.integers(0, 2**32 - 1))


def _bits(vals) -> bytes:
    return struct.pack(f"<{len(vals)}d", *vals)


def _pose_msg(stamp, frame, vals) -> PoseStamped:
    m = PoseStamped()
    m.header.stamp.sec, m.header.stamp.nanosec = stamp
    m.header.frame_id = frame
    p, q = m.pose.position, m.pose.orientation
    p.x, p.y, p.z, q.x, q.y, q.z, q.w = vals
    return m


def _odom_msg(stamp, frame, child, vals) -> Odometry:
    m = Odometry()
    m.header.stamp.sec, m.header.stamp.nanosec = stamp
    m.header.frame_id, m.child_frame_id = frame, child
    m.pose.pose.position.x, m.pose.pose.orientation.w = vals[0], vals[1]
    m.twist.twist.linear.x, m.twist.twist.linear.y, m.twist.twist.angular.z = vals[2], vals[3], vals[4]
    m.pose.covariance = [vals[5]] * 36
    m.twist.covariance = [vals[6]] * 36
    return m


def _same_as_rclpy(data: bytes, kind: str) -> None:
    """If the direct read takes these bytes, rclpy takes them too, with the same numbers."""
    fast = ros2_cdr.pose_stamped(data) if kind == "pose" else ros2_cdr.odometry(data)
    if fast is None:
        return
    m = deserialize_message(data, PoseStamped if kind == "pose" else Odometry)  # raises if rclpy refuses
    sec, nsec, frame, a, b = fast
    assert (sec, nsec, frame) == (m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id)
    if kind == "pose":
        p, q = m.pose.position, m.pose.orientation
        assert _bits((*a, *b)) == _bits((p.x, p.y, p.z, q.x, q.y, q.z, q.w))
    else:
        tw = m.twist.twist
        assert _bits((a, b)) == _bits((tw.linear.x, tw.angular.z))


@settings(max_examples=300, deadline=None)
@given(stamps, frames, st.lists(floats, min_size=7, max_size=7))
def test_a_pose_stamped_reads_as_rclpy_reads_it(stamp, frame, vals):
    data = bytes(serialize_message(_pose_msg(stamp, frame, vals)))
    if frame.isascii() and "\0" not in frame:  # the plain form: read directly, never left to rclpy
        assert ros2_cdr.pose_stamped(data) is not None
    _same_as_rclpy(data, "pose")


@settings(max_examples=300, deadline=None)
@given(stamps, frames, frames, st.lists(floats, min_size=7, max_size=7))
def test_an_odometry_reads_as_rclpy_reads_it(stamp, frame, child, vals):
    data = bytes(serialize_message(_odom_msg(stamp, frame, child, vals)))
    if all(s.isascii() and "\0" not in s for s in (frame, child)):
        assert ros2_cdr.odometry(data) is not None
    _same_as_rclpy(data, "odom")


def _mutated(data: bytes, draw) -> bytes:
    b = bytearray(data)
    how = draw(st.sampled_from(["flip", "cut", "extend", "flips"]))
    if how == "cut":
        return bytes(b[:draw(st.integers(0, len(b) - 1))])
    if how == "extend":
        return bytes(b) + draw(st.binary(min_size=1, max_size=16))
    for _ in range(1 if how == "flip" else draw(st.integers(2, 8))):
        i = draw(st.integers(0, len(b) - 1))
        b[i] = draw(st.integers(0, 255))
    return bytes(b)


@settings(max_examples=800, deadline=None)
@given(st.data(), st.sampled_from(["pose", "odom"]), stamps, st.sampled_from(["world", "odom", "a" * 9]))
def test_damaged_bytes_are_read_directly_only_where_rclpy_reads_the_same(data, kind, stamp, frame):
    vals = [0.5, -1.25, 0.0, 0.0, 0.0, math.sin(0.3), math.cos(0.3)]
    msg = _pose_msg(stamp, frame, vals) if kind == "pose" else _odom_msg(stamp, frame, "base_link", vals)
    _same_as_rclpy(_mutated(bytes(serialize_message(msg)), data.draw), kind)


def test_what_is_not_the_plain_form_is_left_to_rclpy():
    good = bytes(serialize_message(_pose_msg((5, 7), "world", [0.0] * 6 + [1.0])))
    assert ros2_cdr.pose_stamped(good) == (5, 7, "world", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))
    big_endian = b"\x00\x00" + good[2:]
    no_nul = good[:21] + b"X" + good[22:]  # "world" is at 16..20, its NUL at 21
    for bad in (big_endian, no_nul, good[:-1], good + b"\x00" * 4, b"", good[:4]):
        assert ros2_cdr.pose_stamped(bad) is None
    assert ros2_cdr.odometry(good) is None  # a PoseStamped is not an Odometry


ascii_frames = st.from_regex(r"[A-Za-z0-9_/]{0,20}", fullmatch=True)


def _same_bytes_but_padding(ours: bytes, theirs: bytes, frame: str) -> None:
    """rclpy leaves the padding after a Header's frame id as it found the buffer (not zeroed):
    every other byte must be the same, and ours pads with zeros."""
    start = 4 + 12 + len(frame) + 1
    end = 4 + (12 + len(frame) + 1 + 7) // 8 * 8
    assert len(ours) == len(theirs)
    assert ours[:start] == theirs[:start] and ours[end:] == theirs[end:]
    assert ours[start:end] == bytes(end - start)


@settings(max_examples=300, deadline=None)
@given(floats, floats, stamps, ascii_frames)
def test_the_commands_written_are_the_bytes_rclpy_writes(v, om, stamp, frame):
    from geometry_msgs.msg import Twist, TwistStamped

    t = Twist()
    t.linear.x, t.angular.z = v, om
    assert ros2_cdr.twist(v, om) == bytes(serialize_message(t))
    ts = TwistStamped()
    ts.header.stamp.sec, ts.header.stamp.nanosec = stamp
    ts.header.frame_id = frame
    ts.twist = t
    ours = ros2_cdr.twist_stamped(*stamp, frame, v, om)
    _same_bytes_but_padding(ours, bytes(serialize_message(ts)), frame)
    back = deserialize_message(ours, TwistStamped)
    assert (back.header.stamp.sec, back.header.stamp.nanosec, back.header.frame_id) == (*stamp, frame)
    assert _bits((back.twist.linear.x, back.twist.angular.z)) == _bits((v, om))


@settings(max_examples=300, deadline=None)
@given(stamps, ascii_frames, floats, floats, st.lists(floats, min_size=4, max_size=4),
       st.lists(floats, min_size=36, max_size=36))
def test_the_fused_pose_written_is_the_bytes_rclpy_writes(stamp, frame, x, y, q, cov):
    from geometry_msgs.msg import PoseWithCovarianceStamped

    m = PoseWithCovarianceStamped()
    m.header.stamp.sec, m.header.stamp.nanosec = stamp
    m.header.frame_id = frame
    m.pose.pose.position.x, m.pose.pose.position.y = x, y
    o = m.pose.pose.orientation
    o.x, o.y, o.z, o.w = q
    m.pose.covariance = cov
    ours = ros2_cdr.pose_with_covariance_stamped(*stamp, frame, x, y, q, cov)
    _same_bytes_but_padding(ours, bytes(serialize_message(m)), frame)
    back = deserialize_message(ours, PoseWithCovarianceStamped)
    p, bo = back.pose.pose.position, back.pose.pose.orientation
    assert _bits((p.x, p.y, p.z, bo.x, bo.y, bo.z, bo.w, *back.pose.covariance)) == _bits((x, y, 0.0, *q, *cov))
