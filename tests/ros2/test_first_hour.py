"""A lab's first hour: a mapping that does not match the lab is told in one line naming the
robot, the topic and the cause, before any robot moves. The test world is started with the
lab's side of the mismatch; fleet runs with its own config, as a lab's first try would."""

from __future__ import annotations

import json
import pytest

from tests.ros2.helpers import finish, resolved, ros2_experiment, start_run, truth_rows, write
from tracker_sim.testworld.launch import TestWorld

IDS = ["r1", "r2", "r3", "r4", "r5"]


def _ros2(data: dict, **over) -> dict:
    d = json.loads(json.dumps(data))
    d["world"]["ros2"].update(over)
    return d


# (case, the lab's world, fleet's config, the test world's mocap options, what the line says)
CASES = [
    ("cmd type", {"cmd_type": "Twist"}, {"cmd_type": "TwistStamped"}, {},
     ["r1 (no base subscribes to /r1/cmd_vel as geometry_msgs/msg/TwistStamped",
      "the topic carries geometry_msgs/msg/Twist (world.ros2.cmd_type is TwistStamped)"]),
    ("frame", {"frame_id": "map"}, {}, {},
     ["r1 (no fix:", "in frame 'map' refused on /vrpn_mocap/scarab_a/pose (world.ros2.frame_id is 'world')"]),
    ("mocap clock ahead", {}, {}, {"clock_offset": 0.2},
     ["r1 (no fix:", "s in the future on /vrpn_mocap/scarab_a/pose: the publisher's clock is ahead of this host's"]),
    ("mocap name typo", {}, {"robots": {"r1": {"mocap_name": "scarab_aa", "offset": [0.03, 0.0, 90.0]}}}, {},
     ["r1 (no fix: nothing on /vrpn_mocap/scarab_aa/pose; the mocap publishes /vrpn_mocap/scarab_a/pose, which no "
      "robot maps to (world.ros2.robots.r1.mocap_name: did you mean 'scarab_a'?)"]),
]


@pytest.mark.parametrize("case,lab,ours,mocap,says", CASES, ids=[c[0] for c in CASES])
def test_a_mismatch_is_one_line_naming_robot_topic_and_cause_before_any_robot_moves(
        tmp_path, domain_id, case, lab, ours, mocap, says):
    base = ros2_experiment("first-hour", domain_id, duration_s=20.0)
    base["world"]["ros2"]["start_timeout_s"] = 3.0
    (tmp_path / "lab").mkdir()
    world_cfg = write(tmp_path / "lab", _ros2(base, **lab))
    ours_cfg = write(tmp_path, _ros2(base, **ours))
    logs = tmp_path / "truth"
    world = TestWorld(resolved(world_cfg), logs, mocap=mocap)
    try:
        code, out = finish(start_run(ours_cfg, tmp_path / "run"), timeout_s=120)
    finally:
        world.stop()
    assert code == 1, out[-3000:]
    _says_it_once(out, tmp_path, says, logs)


def _says_it_once(out: str, tmp_path, says, logs) -> None:
    lines = [ln for ln in out.splitlines() if ln.startswith("FAILED") and "not ready at the start" in ln]
    assert len(lines) == 1, out[-3000:]
    line = lines[0]
    assert "nothing was commanded" in line and all(s in line for s in says), line
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert any(all(s in f for s in says) for f in summary["failures"]), summary["failures"]
    # no base was driven: every truth row of every robot stands still
    for rid in IDS:
        rows = truth_rows(logs, rid)
        assert rows and all(r["v"] == 0.0 and r["omega"] == 0.0 for r in rows), (rid, rows[-3:])


def test_a_second_commander_on_a_robots_cmd_vel_keeps_the_run_from_starting(tmp_path, domain_id):
    import subprocess
    import sys

    base = ros2_experiment("first-hour", domain_id, duration_s=20.0)
    base["world"]["ros2"]["start_timeout_s"] = 3.0
    cfg = write(tmp_path, base)
    logs = tmp_path / "truth"
    world = TestWorld(resolved(cfg), logs)
    teleop = subprocess.Popen([sys.executable, "-m", "tests.ros2.teleop", "/r3/cmd_vel", str(domain_id)],
                              stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert teleop.stdout.readline().strip() == "ready"
        code, out = finish(start_run(cfg, tmp_path / "run"), timeout_s=120)
    finally:
        teleop.stdin.close()
        teleop.wait(20)
        world.stop()
    assert code == 1, out[-3000:]
    _says_it_once(out, tmp_path, ["r3 (/teleop_twist_keyboard also publishes to /r3/cmd_vel: the robot would have "
                                  "two commanders (a teleop left running?))"], logs)


def test_a_stop_that_reaches_no_base_is_told_naming_the_robot(tmp_path, domain_id):
    """A stop is received only by a matched reader: a base whose driver left (here: shut down
    cleanly, so DDS unmatches it at once) received none of the final stops, and the run says so."""
    import signal

    from tests.ros2.helpers import moving, wait_until

    base = ros2_experiment("stop-unheard", domain_id, duration_s=60.0, criterion={"kind": "none"})
    cfg = write(tmp_path, base)
    logs = tmp_path / "truth"
    world = TestWorld(resolved(cfg), logs)
    try:
        run = start_run(cfg, tmp_path / "run")
        wait_until(lambda: moving(logs, IDS), 60, "every robot driving")
        world.kill("robot-r3", signal.SIGTERM)  # its driver shuts down: its sensors go quiet too
        code, out = finish(run, timeout_s=120)
    finally:
        world.stop()
    assert code == 1, out[-3000:]
    told = [ln for ln in out.splitlines() if "the stop reached no base of" in ln]
    assert told == ["FAILED     world: the stop reached no base of r3: nothing subscribes to their cmd_vel (a driver "
                    "gone?); only the bases' own cmd_vel timeout stops them"], out[-3000:]
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["tracker_counts"]["ros_stops_unheard"] == 1
