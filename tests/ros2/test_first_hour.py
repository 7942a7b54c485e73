"""A lab's first hour: a mapping that does not match the lab is told in one line naming the
robot, the topic and the cause, before any robot moves. The test world is started with the
lab's side of the mismatch; fleet runs with its own config, as a lab's first try would."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
import yaml

from tests.ros2.helpers import finish, resolved, ros2_experiment, start_run, truth_rows, write
from tracker_sim.testworld.launch import TestWorld

IDS = ["r1", "r2", "r3", "r4", "r5"]
ROOT = Path(__file__).resolve().parents[2]


def _ros2(data: dict, **over) -> dict:
    d = json.loads(json.dumps(data))
    d["world"]["ros2"].update(over)
    return d


START_S = 4.0  # the start's wait in these runs (discovery on loopback takes under a second)
NOT_STARTED = "FAILED     world: not started: "

# (case, the lab's world, fleet's config, the test world's mocap options, what r1's line says)
CASES = [
    ("cmd type", {"cmd_type": "Twist"}, {"cmd_type": "TwistStamped"}, {},
     ["r1: no base subscribes to /r1/cmd_vel as geometry_msgs/msg/TwistStamped: the topic carries "
      "geometry_msgs/msg/Twist (world.ros2.cmd_type is TwistStamped)"]),
    ("frame", {"frame_id": "map"}, {}, {},
     ["r1: no fix: ", "in frame 'map' refused on /vrpn_mocap/scarab_a/pose (world.ros2.frame_id is 'world')"]),
    ("mocap clock ahead", {}, {}, {"clock_offset": 0.2},
     ["r1: no fix: ", "s in the future on /vrpn_mocap/scarab_a/pose: the publisher's clock is ahead of this host's"]),
    # 40 ms ahead: inside future_s (50 ms), so every fix would be taken, skewed; the median says it
    ("mocap clock a little ahead", {}, {}, {"clock_offset": 0.045, "latency": 0.005},
     ["r1: the stamps on /vrpn_mocap/scarab_a/pose run ", " ms ahead of this host's clock (median of ",
      "world.ros2.max_clock_ahead_s 10 ms): synchronise the two hosts' clocks"]),
    ("mocap name typo", {}, {"robots": {"r1": {"mocap_name": "scarab_aa", "offset": [0.03, 0.0, 90.0]}}}, {},
     ["r1: no fix: nothing on /vrpn_mocap/scarab_aa/pose; the mocap publishes /vrpn_mocap/scarab_a/pose, which no "
      "robot maps to (world.ros2.robots.r1.mocap_name: did you mean 'scarab_a'?)"]),
    ("y-up mocap", {}, {}, {"up": "y"},
     ["r1: no fix: ", "tilted 90 deg from the floor on /vrpn_mocap/scarab_a/pose: the mocap's up axis is not z"]),
]


def _doctor(cfg) -> tuple[int, str]:
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-m", "fleet", "doctor", str(cfg), "--wait", "1"], capture_output=True,
                          text=True, timeout=120)
    return done.returncode, done.stdout + done.stderr


@pytest.mark.parametrize("case,lab,ours,mocap,says", CASES, ids=[c[0] for c in CASES])
@pytest.mark.slow
def test_a_mismatch_is_one_line_naming_robot_topic_and_cause_before_any_robot_moves(
        tmp_path, domain_id, case, lab, ours, mocap, says):
    base = ros2_experiment("first-hour", domain_id, duration_s=20.0)
    base["world"]["ros2"]["start_timeout_s"] = START_S
    (tmp_path / "lab").mkdir()
    world_cfg = write(tmp_path / "lab", _ros2(base, **lab))
    ours_cfg = write(tmp_path, _ros2(base, **ours))
    logs = tmp_path / "truth"
    world = TestWorld(resolved(world_cfg), logs, mocap=mocap)
    try:
        doctor_code, doctor_out = _doctor(ours_cfg)
        code, out = finish(start_run(ours_cfg, tmp_path / "run"), timeout_s=120)
    finally:
        world.stop()
    line = _says_it_once(code, out, tmp_path, "r1", says, logs)
    # fleet doctor says the very same line (its own counts and times), under its table, and exits 1
    assert doctor_code == 1, doctor_out[-3000:]
    assert _shape(f"PROBLEM    {line}") in map(_shape, doctor_out.splitlines()), doctor_out[-3000:]


def _shape(line: str) -> str:
    """A line with its numbers blanked: the doctor's counts and medians are its own."""
    return re.sub(r"[-+]?\d+(\.\d+)?", "#", line)


def _says_it_once(code: int, out: str, tmp_path, rid: str, says, logs) -> str:
    """The run was refused (exit 2): one line for the robot naming topic and cause, on the
    console and in summary.json, then that nothing was commanded; no base moved. The line."""
    assert code == 2, out[-3000:]
    lines = [ln[len(NOT_STARTED):] for ln in out.splitlines() if ln.startswith(NOT_STARTED + rid + ": ")]
    assert len(lines) == 1 and all(s in lines[0] for s in says), out[-3000:]
    assert any(ln.startswith(NOT_STARTED + "nothing was commanded") for ln in out.splitlines()), out[-3000:]
    assert "verdict    REFUSED" in out, out[-3000:]
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["verdict"] == "refused" and "world: not started: " + lines[0] in summary["failures"], summary
    # no base was driven: every truth row of every robot stands still
    for r in IDS:
        rows = truth_rows(logs, r)
        assert rows and all(row["v"] == 0.0 and row["omega"] == 0.0 for row in rows), (r, rows[-3:])
    return lines[0]


@pytest.mark.slow
def test_a_second_commander_on_a_robots_cmd_vel_keeps_the_run_from_starting(tmp_path, domain_id):
    import subprocess
    import sys

    base = ros2_experiment("first-hour", domain_id, duration_s=20.0)
    base["world"]["ros2"]["start_timeout_s"] = START_S
    cfg = write(tmp_path, base)
    logs = tmp_path / "truth"
    world = TestWorld(resolved(cfg), logs)
    teleop = subprocess.Popen([sys.executable, "-m", "tests.ros2.teleop", "/r3/cmd_vel", str(domain_id)],
                              stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert teleop.stdout.readline().strip() == "ready"
        doctor_code, doctor_out = _doctor(cfg)
        code, out = finish(start_run(cfg, tmp_path / "run"), timeout_s=120)
    finally:
        teleop.stdin.close()
        teleop.wait(20)
        world.stop()
    line = _says_it_once(code, out, tmp_path, "r3", ["r3: /teleop_twist_keyboard also publishes to /r3/cmd_vel: the "
                                                      "robot would have two commanders (a teleop left running?)"], logs)
    assert doctor_code == 1 and _shape(f"PROBLEM    {line}") in map(_shape, doctor_out.splitlines()), doctor_out[-3000:]
    assert "other publishers: /teleop_twist_keyboard" in doctor_out, doctor_out[-3000:]


@pytest.mark.slow
def test_the_doctor_on_the_fig8_test_world_says_every_robot_is_ready(tmp_path, domain_id):
    """`fleet doctor` on the shipped test-world config, against its test world: exit 0 and a
    table per robot (its cmd_vel's reader, odometry and mocap with rate, frame and clock)."""
    data = yaml.safe_load((ROOT / "configs/ros2/fig08_testworld.yaml").read_text())
    data["world"]["ros2"]["domain_id"] = domain_id
    cfg = write(tmp_path, {**data, "name": "doctor-fig08"})
    world = TestWorld(resolved(cfg), tmp_path / "truth")
    try:
        code, out = _doctor(cfg)
    finally:
        world.stop()
    assert code == 0, out[-3000:]
    lines = out.splitlines()
    for rid in IDS:
        assert f"{rid}  ready" in lines, out
    assert "  cmd    /r1/cmd_vel  readers: /testworld_r1 (geometry_msgs/msg/Twist, reliable, volatile)  other " \
           "publishers: none" in lines, out
    mocap = next(ln for ln in lines if ln.startswith("  mocap  /vrpn_mocap/r2/pose"))
    assert " Hz  frame 'world'  stamp-receipt " in mocap and "tilt 0 deg" in mocap, mocap
    assert lines[-1].startswith("fleet doctor: every robot ready"), out


def _while_driving(tmp_path, domain_id, name: str, act) -> tuple[int, str]:
    """A 60 s run on the test world; once every robot drives, act(world, logs); then the run's
    end: (exit code, output)."""
    from tests.ros2.helpers import moving, wait_until

    cfg = write(tmp_path, ros2_experiment(name, domain_id, duration_s=60.0, criterion={"kind": "none"}))
    logs = tmp_path / "truth"
    world = TestWorld(resolved(cfg), logs)
    try:
        run = start_run(cfg, tmp_path / "run")
        wait_until(lambda: moving(logs, IDS), 60, "every robot driving")
        act(world, logs)
        return finish(run, timeout_s=120)
    finally:
        world.stop()


@pytest.mark.slow
def test_a_base_whose_driver_restarts_mid_run_stops_every_robot(tmp_path, domain_id):
    """Its cmd_vel loses its reader: a world fault naming robot and topic, like a lost sensor
    (stop-all): every robot stops, the run fails."""
    import signal

    from tests.ros2.helpers import all_stopped, wait_until

    def restart(world, logs):
        world.kill("robot-r3", signal.SIGUSR1)  # its driver restarts: no reader on /r3/cmd_vel for 2 s
        wait_until(lambda: all_stopped(logs, [r for r in IDS if r != "r3"]), 15, "the others standing")

    code, out = _while_driving(tmp_path, domain_id, "driver-restart", restart)
    assert code == 1, out[-3000:]
    told = [ln for ln in out.splitlines() if ln.startswith("FAILED     world: robot r3: no base subscribes")]
    assert len(told) == 1 and "to /r3/cmd_vel any more at t = " in told[0] and \
        told[0].endswith("(its driver restarted or died?); stopped; every robot stopped, the run ends"), out[-3000:]
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["tracker_counts"]["ros_base_left"] == 1


@pytest.mark.slow
def test_a_stop_that_reaches_no_base_is_told_naming_the_robot(tmp_path, domain_id):
    """A stop is received only by a matched reader: a base whose driver left (here: shut down
    cleanly, so DDS unmatches it at once) received none of the final stops, and the run says so."""
    import signal

    # its driver shuts down: its sensors go quiet too
    code, out = _while_driving(tmp_path, domain_id, "stop-unheard",
                               lambda world, logs: world.kill("robot-r3", signal.SIGTERM))
    assert code == 1, out[-3000:]
    told = [ln for ln in out.splitlines() if "the stop reached no base of" in ln]
    assert told == ["FAILED     world: the stop reached no base of r3: nothing subscribes to their cmd_vel (a driver "
                    "gone?); only the bases' own cmd_vel timeout stops them"], out[-3000:]
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["tracker_counts"]["ros_stops_unheard"] == 1


@pytest.mark.untimed
def test_an_rmw_fleet_cannot_load_is_one_line_and_exit_2(tmp_path, domain_id):
    """RMW_IMPLEMENTATION naming an RMW not in fleet's environment (cyclonedds, say): one line
    naming it, exit 2, from `fleet doctor` and from `fleet run` alike; rclpy fails before any
    DDS traffic, so the unconfined network is never reached."""
    import os
    import subprocess
    import sys

    base = ros2_experiment("rmw", domain_id, duration_s=5.0)
    base["world"]["ros2"]["network"] = "system"  # the lab's environment as it is, RMW_IMPLEMENTATION with it
    cfg = write(tmp_path, base)
    env = {**os.environ, "RMW_IMPLEMENTATION": "rmw_nonexistent_cpp"}
    says = "world.ros2: ROS 2 did not start with RMW_IMPLEMENTATION=rmw_nonexistent_cpp: "
    doctor = subprocess.run([sys.executable, "-m", "fleet", "doctor", str(cfg)], capture_output=True, text=True,
                            timeout=60, env=env)
    assert doctor.returncode == 2 and says in doctor.stderr and "Traceback" not in doctor.stderr, doctor.stderr
    run = subprocess.run([sys.executable, "-m", "fleet", "run", str(cfg), "--out", str(tmp_path / "run")],
                         capture_output=True, text=True, timeout=120, env=env)
    assert run.returncode == 2 and says in run.stdout + run.stderr, (run.stdout + run.stderr)[-3000:]


@pytest.mark.slow
def test_the_runs_summary_carries_each_sources_clock_offset(tmp_path, domain_id):
    """A mocap 45 ms ahead with 5 ms of latency (the refused case above): the tracker's counts
    say its stamps ran ~40 ms ahead of their receipt, and the odometry's ~0."""
    base = ros2_experiment("first-hour", domain_id, duration_s=20.0)
    base["world"]["ros2"]["start_timeout_s"] = START_S
    cfg = write(tmp_path, base)
    world = TestWorld(resolved(cfg), tmp_path / "truth", mocap={"clock_offset": 0.045, "latency": 0.005})
    try:
        code, out = finish(start_run(cfg, tmp_path / "run"), timeout_s=120)
    finally:
        world.stop()
    assert code == 2, out[-3000:]
    tc = json.loads((tmp_path / "run" / "summary.json").read_text())["tracker_counts"]
    assert 25_000 < tc["ros_mocap_offset_us"] < 45_000 and abs(tc["ros_odom_offset_us"]) < 20_000, tc
