"""What keeps a ROS 2 world's run from starting (tracker_sim.worlds.ros2_ready), on a world
stand-in (pure logic: the counts and the graph a test gives), and the refused verdict."""

from __future__ import annotations

import collections
import math
from types import SimpleNamespace

import pytest

from fleet.config.world import Ros2
from fleet.run.verdict import decide
from tracker_sim.worlds import ros2_ready as ready
from tracker_sim.worlds.ros2_checks import check_fix, quaternion_of_yaw, stamp_reason, tilt_deg

NOW = 1_800_000_000 * 10**9


class Pub:
    def __init__(self, n):
        self.n = n

    def get_subscription_count(self):
        return self.n


class Node:
    def __init__(self, publishers=()):
        self.publishers = publishers

    def get_name(self):
        return "fleet_tracker"

    def get_publishers_info_by_topic(self, topic):
        return [SimpleNamespace(node_namespace="/", node_name=name) for name in self.publishers if topic == "/r1/cmd_vel"]

    def get_topic_names_and_types(self):
        return [("/r1/cmd_vel", ["geometry_msgs/msg/Twist"])]


def world(seen=10, refused=None, offsets=(-0.015,), subscribed=1, publishers=(), **cfg):
    """One robot r1 whose mocap and odometry each sent `seen` messages, `refused` of which were
    refused {(kind, reason): (count, example)}, stamps at `offsets` [s] from their receipt."""
    offset_ns = collections.defaultdict(collections.deque)
    for kind in ("mocap", "odom"):
        offset_ns[(kind, 0)].extend(int(o * 1e9) for o in offsets)
    return SimpleNamespace(
        ids=["r1"], cfg=Ros2(**cfg), cmd_pubs=[Pub(subscribed)], node=Node(publishers), unmapped=set(),
        topics={"r1": {"cmd": "/r1/cmd_vel", "odom": "/r1/odom", "mocap": "/vrpn_mocap/r1/pose"}},
        seen={("mocap", 0): {"count": seen}, ("odom", 0): {"count": seen}},
        refused=[{k: list(v) for k, v in (refused or {}).items()}], offset_ns=offset_ns,
        cmd_type_name="geometry_msgs/msg/Twist")


def test_a_robot_whose_sources_deliver_and_whose_base_listens_has_no_problem():
    w = world()
    assert ready.complete(w) and ready.problems(w) == []


def test_a_source_counts_as_delivering_only_when_most_of_what_it_sent_passed():
    # a few fixes taken out of many refused (a busy host stamped their receipt late) is no fix
    w = world(seen=10, refused={("mocap", "future"): (6, 0.185)})
    assert not ready.delivers(w, 0, "mocap") and ready.delivers(w, 0, "odom")
    assert ready.problems(w) == ["r1: no fix: 6 stamped 0.185 s in the future on /vrpn_mocap/r1/pose: the publisher's "
                                 "clock is ahead of this host's (world.ros2.future_s 0.05 s)"]
    assert ready.delivers(world(seen=10, refused={("mocap", "future"): (5, 0.185)}), 0, "mocap")


@pytest.mark.parametrize("offset, says", [
    (0.03, "r1: the stamps on /vrpn_mocap/r1/pose run 30.0 ms ahead of this host's clock (median of 3, stamp "
           "against receipt; world.ros2.max_clock_ahead_s 10 ms): synchronise the two hosts' clocks (chrony or PTP)"),
    (-0.3, "r1: the stamps on /vrpn_mocap/r1/pose run 300.0 ms behind this host's clock (median of 3; "
           "world.ros2.max_clock_behind_s 250 ms): a clock behind this host's, or a slow link"),
])
def test_a_clock_offset_beyond_its_bound_is_told_with_the_numbers(offset, says):
    w = world(offsets=(offset, offset, offset))
    got = ready.problems(w)
    assert got[0] == says and got[1].startswith("r1: the stamps on /r1/odom run ")
    assert ready.problems(world(offsets=(0.009, -0.2))) == []  # inside both bounds


def test_the_median_offset_shrugs_off_a_late_receipt():
    assert ready.offset_s(world(offsets=(-0.015, -0.016, 0.3)), 0, "mocap") == pytest.approx(-0.015)


def test_days_behind_is_a_simulated_clock_and_use_sim_time_is_refused_in_one_line():
    w = world(seen=10, refused={("odom", "old"): (10, -1.7e9)})
    (line,) = ready.problems(w)
    assert line.startswith("r1: no odometry: 10 stamped 1700000000 s in the past on /r1/odom: a simulated or replayed "
                           "clock: fleet stamps and judges on this host's wall clock, so use_sim_time is not supported")


def test_no_base_and_a_second_commander_are_each_a_line():
    w = world(subscribed=0, publishers=("teleop_twist_keyboard",))
    assert ready.problems(w) == [
        "r1: no base subscribes to /r1/cmd_vel as geometry_msgs/msg/Twist (is the base's driver running, on this ROS "
        "domain?)",
        "r1: /teleop_twist_keyboard also publishes to /r1/cmd_vel: the robot would have two commanders (a teleop left "
        "running?)"]


def test_a_y_up_mocap_is_tilted_and_refused():
    # Motive's Y-up: the body turned -90 deg about x, then its heading
    x1, w1 = -math.sin(math.pi / 4), math.cos(math.pi / 4)
    z2, w2 = math.sin(0.35), math.cos(0.35)
    q = (x1 * w2, -x1 * z2, w1 * z2, w1 * w2)
    assert tilt_deg(*q) == pytest.approx(90.0)
    assert tilt_deg(*quaternion_of_yaw(2.0)) == pytest.approx(0.0, abs=1e-6)
    args = dict(frame="world", stamp_ns=NOW, now_ns=NOW, want_frame="world", max_age_s=0.5, future_s=0.05)
    assert check_fix((1.0, 0.1, -2.0), q, **args) == "tilted"
    assert check_fix((1.0, 0.1, -2.0), q, **args, max_tilt_deg=95.0) != "tilted"


def test_a_future_stamp_is_judged_against_its_receipt_not_the_drain():
    # received 0.2 s before the tracker took it: 0.1 s ahead of its receipt, so refused
    assert stamp_reason(NOW - 10**8, NOW, 0.5, 0.05, received_ns=NOW - 2 * 10**8) == "future"
    assert stamp_reason(NOW - 10**8, NOW, 0.5, 0.05) is None  # against the drain alone it looked fine


def test_a_refused_world_is_the_verdict_refused_exit_2_with_only_its_lines():
    lines = ["world: not started: r1: no fix: nothing on /vrpn_mocap/r1/pose",
             "world: not started: nothing was commanded (1 problem above)"]
    v = decide("finished", "circle", False, lines + ["no formation to judge: no complete truth sample"])
    assert v == {"passed": False, "verdict": "refused", "failures": lines, "exit_code": 2}
    assert decide("interrupted", "circle", False, lines)["exit_code"] == 130
