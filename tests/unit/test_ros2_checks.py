"""What a ROS 2 world lets reach the EKF (tracker_sim.worlds.ros2_checks), and its config."""

from __future__ import annotations

import math
import subprocess
import sys

import pytest
import yaml
from hypothesis import given, strategies as st

from tracker_sim.worlds.ros2_checks import (body_from_marker, check_fix, check_odometry, marker_from_body,
                                            quaternion_of_yaw, yaw_of)

NOW = 1_800_000_000 * 10**9
GOOD = dict(frame="world", stamp_ns=NOW - 10**7, now_ns=NOW, want_frame="world", max_age_s=0.5, future_s=0.05)


def fix(p=(1.0, 2.0, 0.0), q=quaternion_of_yaw(0.3), **over):
    return check_fix(p, q, **{**GOOD, **over})


def test_a_good_fix_is_the_body_pose():
    x, y, th = fix()
    assert (x, y) == (1.0, 2.0) and th == pytest.approx(0.3)


@pytest.mark.parametrize("p, q, over, reason", [
    ((math.nan, 0.0, 0.0), quaternion_of_yaw(0.0), {}, "nonfinite"),
    ((0.0, math.inf, 0.0), quaternion_of_yaw(0.0), {}, "nonfinite"),
    ((0.0, 0.0, 0.0), (0.0, 0.0, math.nan, 1.0), {}, "nonfinite"),
    ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0), {}, "quaternion"),
    ((0.0, 0.0, 0.0), (0.0, 0.0, 0.5, 0.5), {}, "quaternion"),
    ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 2.0), {}, "quaternion"),
    ((0.0, 0.0, 0.0), quaternion_of_yaw(0.0), {"frame": "camera"}, "frame"),
    ((0.0, 0.0, 0.0), quaternion_of_yaw(0.0), {"stamp_ns": NOW + 10**9}, "future"),
    ((0.0, 0.0, 0.0), quaternion_of_yaw(0.0), {"stamp_ns": NOW - 10**9}, "old"),
])
def test_bad_fixes_are_refused_with_their_reason(p, q, over, reason):
    assert fix(p, q, **over) == reason


def test_odometry_checks():
    args = dict(stamp_ns=NOW, now_ns=NOW, max_age_s=0.5, future_s=0.05, speed_bound=3.0)
    assert check_odometry(0.2, -0.5, **args) == (0.2, -0.5)
    assert check_odometry(math.nan, 0.0, **args) == "nonfinite"
    assert check_odometry(0.0, math.inf, **args) == "nonfinite"
    assert check_odometry(50.0, 0.0, **args) == "implausible"
    assert check_odometry(0.1, 0.0, **{**args, "stamp_ns": NOW + 10**9}) == "future"


@given(st.floats(-math.pi, math.pi))
def test_yaw_round_trips_through_the_quaternion(yaw):
    assert math.remainder(yaw_of(*quaternion_of_yaw(yaw)) - yaw, 2 * math.pi) == pytest.approx(0.0, abs=1e-9)


@given(st.floats(-5, 5), st.floats(-5, 5), st.floats(-math.pi, math.pi), st.floats(-0.2, 0.2), st.floats(-0.2, 0.2),
       st.floats(-180, 180))
def test_marker_offset_is_undone_exactly(x, y, th, dx, dy, dyaw):
    """The test world's mocap reports marker = body * offset; the world takes body = marker * offset^-1."""
    mx, my, mth = marker_from_body(x, y, th, (dx, dy, dyaw))
    bx, by, bth = body_from_marker(mx, my, mth, (dx, dy, dyaw))
    assert (bx, by) == (pytest.approx(x, abs=1e-9), pytest.approx(y, abs=1e-9))
    assert math.remainder(bth - th, 2 * math.pi) == pytest.approx(0.0, abs=1e-9)


def test_a_marker_ahead_of_the_axle_is_pinned():
    """Sign convention: a marker 10 cm ahead of a robot facing +y sits at +y; its yaw 90 deg more."""
    mx, my, mth = marker_from_body(0.0, 0.0, math.pi / 2, (0.1, 0.0, 90.0))
    assert (mx, my) == (pytest.approx(0.0, abs=1e-12), pytest.approx(0.1)) and mth == pytest.approx(math.pi)


BASE = {"name": "r", "robots": {"count": 2}, "law": {"name": "circular-vision", "kappa": 0.05, "omega0": 0.2},
        "clock": {"mode": "realtime"}}


@pytest.mark.parametrize("world, clock, words", [
    ({"kind": "ros2", "ros2": {"topics": {"cmd": "/cmd_vel"}}}, None, "must contain {id}"),
    ({"kind": "ros2", "ros2": {"cmd_type": "Twist3D"}}, None, "cmd_type"),
    ({"kind": "ros2", "ros2": {"domain_id": 300}}, None, "domain_id"),
    ({"kind": "ros2"}, {"mode": "lockstep"}, "set clock.mode realtime"),
    ({"kind": "ros2"}, {"mode": "realtime", "time_scale": 5}, "time_scale must be 1"),
    ({"kind": "ros2", "ros2": {"robots": {"r9": {}}}}, None, "unknown robots ['r9']"),
    ({"kind": "ros2", "ros2": {"topics": {"odom": "/{id}/odom{x}"}}}, None, "the only placeholder"),
    ({"kind": "sim", "ros2": {}}, None, "kind sim"),
    ({"kind": "ros2", "ros2": {"frame_id": "/world"}}, None, "must not start with / (tf2 refuses"),
    ({"kind": "ros2", "ros2": {"robots": {"r1": {"mocap_name": "2a"}}}}, None,
     "mocap_name '2a' makes the mocap topic '/vrpn_mocap/2a/pose', which is not a ROS 2 topic name"),
])
def test_bad_ros2_config_is_exit_2_with_one_line(tmp_path, world, clock, words):
    cfg = tmp_path / "bad.yaml"
    cfg.write_text(yaml.safe_dump({**BASE, "world": world, **({"clock": clock} if clock else {})}))
    done = subprocess.run([sys.executable, "-m", "fleet", "validate", str(cfg)], capture_output=True, text=True)
    assert done.returncode == 2
    err = (done.stderr + done.stdout).strip()
    assert "Traceback" not in err and words in err and str(cfg) in err, err
    assert len(err.splitlines()) <= 2, err


def test_the_ros2_topics_follow_templates_and_overrides():
    from fleet.config import resolve
    from fleet.config_io import parse_experiment
    from tracker_sim.worlds.ros2 import topics_for

    exp = resolve(parse_experiment({**BASE, "world": {"kind": "ros2", "ros2": {
        "robots": {"r2": {"mocap_name": "scarab_b", "cmd": "/base_two/cmd_vel"}}}}}, "t"))
    t = topics_for(exp)
    assert t["r1"] == {"cmd": "/r1/cmd_vel", "odom": "/r1/odom", "mocap": "/vrpn_mocap/r1/pose", "truth": None,
                       "fused": "/fleet/r1/pose"}
    assert t["r2"]["cmd"] == "/base_two/cmd_vel" and t["r2"]["mocap"] == "/vrpn_mocap/scarab_b/pose"


def test_the_readme_real_robots_snippet_validates(tmp_path):
    import re

    from fleet.config_io import load_experiment

    from tests.conftest import docs_text

    readme = docs_text()
    block = next(b for b in re.findall(r"```yaml\n(.*?)```", readme, re.S) if "kind: ros2" in b)
    cfg = tmp_path / "lab.yaml"
    cfg.write_text(yaml.safe_dump({**BASE, **yaml.safe_load(block)}))
    exp = load_experiment(cfg)
    assert exp.world.ros2.cmd_type == "TwistStamped" and exp.world.ros2.robots["r1"].mocap_name == "scarab_a"


def test_the_shipped_ros2_config_validates():
    from pathlib import Path

    from fleet.config_io import load_experiment

    exp = load_experiment(Path(__file__).resolve().parents[2] / "configs" / "ros2" / "fig08_testworld.yaml")
    assert exp.world.kind == "ros2" and exp.world.ros2.topics.truth == "/testworld/{id}/truth"


@pytest.mark.parametrize("rid", ["1r", "r-1"])
def test_a_robot_id_that_makes_no_ros_name_is_one_line_not_a_traceback(tmp_path, rid):
    cfg = tmp_path / "bad.yaml"
    cfg.write_text(yaml.safe_dump({**BASE, "robots": {"ids": [rid, "r2"]}, "world": {"kind": "ros2"}}))
    done = subprocess.run([sys.executable, "-m", "fleet", "validate", str(cfg)], capture_output=True, text=True)
    err = (done.stderr + done.stdout).strip()
    assert done.returncode == 2 and "Traceback" not in err and len(err.splitlines()) == 1, err
    assert f"world.ros2: robot id {rid!r} makes the cmd topic '/{rid}/cmd_vel', which is not a ROS 2 topic name" in err
