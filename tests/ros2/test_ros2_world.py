"""fleet on a real ROS 2 graph: the test world (one rclpy process per robot, one for the mocap)
stands in for a lab's hardware; fleet's tracker talks to it over Fast DDS, confined to
loopback. Stops are judged on the test world's own ground truth."""

from __future__ import annotations

import json
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.ros2.helpers import (all_stopped, zero_since, finish, moving, pid_of, resolved, ros2_experiment,
                                stalled_s, start_run, wait_until, write)
from tracker_sim.testworld.launch import TestWorld

IDS = ["r1", "r2", "r3", "r4", "r5"]


def _world(tmp_path: Path, data: dict):
    cfg = write(tmp_path, data)
    logs = tmp_path / "truth"
    return cfg, logs, TestWorld(resolved(cfg), logs)


@pytest.mark.slow
@pytest.mark.lasts(90)
def test_fig08_forms_on_the_ros2_test_world_judged_on_its_truth(tmp_path, domain_id):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    # the paper's Fig. 8 (seed 1): strict settling at ~67 s on the test world (86 s in fleet sim);
    # the run stops once it has held for hold_s (110 s at most)
    # clock.max_missed_frac 0.1: on this 2-core machine the test world's six rclpy processes share
    # the cores with fleet, and the hypervisor takes up to half of them in bursts (steal, the
    # summary's host line): 1.7 % of the robot-ticks missed at 26 % steal; before the cuts of
    # docs/ros2.md (2026-12-21) 34 % at ~35 % steal, and 11 % in CI
    data = ros2_experiment("fig08-ros2", domain_id, duration_s=110.0,
                           clock={"mode": "realtime", "max_missed_frac": 0.1}, criterion={"stop_on_pass": True})
    cfg, logs, world = _world(tmp_path, data)
    heard = tmp_path / "fused_r2.jsonl"  # fleet's fused pose of r2, as RViz would take it
    listener = _listen("/fleet/r2/pose", domain_id, heard)
    try:
        code, out = finish(start_run(cfg, tmp_path / "run"), timeout_s=240)
        # the run's end: every robot stopped by fleet's zero, not by its base's timeout
        stops = wait_until(lambda: all_stopped(logs, IDS, hold_s=0.3), 10, "every robot standing at the end")
        # fleet's zero reached each base as it stopped (within a cmd_vel timeout of its last move)
        zeros = {rid: zero_since(logs, rid, row["wall_ns"] - 10**9) for rid, row in stops.items()}
        assert all(z is not None and z - stops[rid]["wall_ns"] <= 5 * 10**8 for rid, z in zeros.items()), \
            (zeros, stops)
    finally:
        listener.terminate()
        listener.communicate(timeout=20)
        world.stop()
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert code == 0, out[-3000:]
    assert summary["formation_passed"] and summary["verdict"] == "passed"
    assert summary["ticks_run"] < 2201  # stopped by its pass, before the 110 s
    assert summary["missed_frac"] <= 0.1
    assert summary["contacts"]["count"] == 0 and "contacts   none" in out
    assert "truth      the ROS 2 world's truth topic" in out
    # the ROS 2 traffic, in and out, decodes with an independent ROS 2 decoder (ros2msg + CDR)
    seen = {}
    with open(tmp_path / "run" / "run.mcap", "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        topics = ["/r2/cmd_vel", "/r2/odom", "/vrpn_mocap/scarab_a/pose", "/testworld/r3/truth"]
        for schema, channel, _msg, decoded in reader.iter_decoded_messages(topics=topics):
            assert schema.encoding == "ros2msg" and channel.message_encoding == "cdr"
            seen.setdefault(channel.topic, decoded)
    assert set(seen) == set(topics)
    last = {}  # the last commands each base got: the stop, more than once
    with open(tmp_path / "run" / "run.mcap", "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _s, channel, _m, m in reader.iter_decoded_messages(topics=[f"/{r}/cmd_vel" for r in IDS]):
            last.setdefault(channel.topic, []).append((m.linear.x, m.angular.z))
    assert all(cmds[-3:] == [(0.0, 0.0)] * 3 for cmds in last.values()), {t: c[-4:] for t, c in last.items()}
    assert seen["/vrpn_mocap/scarab_a/pose"].header.frame_id == "world"
    assert type(seen["/r2/cmd_vel"]).__name__ == "Twist"
    _fused_pose_is_the_robots(heard, logs / "r2.jsonl", summary["tracker_counts"]["ticks"])


def _listen(topic: str, domain_id: int, out: Path) -> subprocess.Popen:
    """A listener process (tests/ros2/listen.py), up and subscribed before fleet starts."""
    import select

    p = subprocess.Popen([sys.executable, "-m", "tests.ros2.listen", topic, str(domain_id), str(out)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=Path(__file__).parents[2])
    if not select.select([p.stdout], [], [], 60)[0]:  # a deadline, not a hang, if it never comes up
        p.kill()
    assert p.stdout.readline().strip() == "ready", p.communicate()[1][-2000:]
    return p


def _fused_pose_is_the_robots(heard: Path, truth_log: Path, ticks: int) -> None:
    """fleet's fused pose on ROS 2 (PoseWithCovarianceStamped, once a tick to whoever subscribes)
    is the robot's pose: stamped on the lab's clock, in the mocap's frame, centimetres from the
    test world's truth at that stamp."""
    import bisect

    rows = [json.loads(line) for line in heard.read_text().splitlines()]
    truth = [json.loads(line) for line in truth_log.read_text().splitlines() if line.endswith("}")]
    assert len(rows) >= 0.9 * ticks, (len(rows), ticks)  # reliable: a tick's pose each, bar the listener's lag
    assert {r["frame"] for r in rows} == {"world"}
    at = [t["wall_ns"] for t in truth]
    errors = []
    for r in rows:
        i = bisect.bisect_left(at, r["stamp_ns"])
        if 0 < i < len(at):
            t = truth[i if at[i] - r["stamp_ns"] < r["stamp_ns"] - at[i - 1] else i - 1]
            errors.append(((r["x"] - t["x"]) ** 2 + (r["y"] - t["y"]) ** 2) ** 0.5)
    errors.sort()
    assert len(errors) > 0.8 * len(rows) and errors[len(errors) // 2] < 0.02, errors[len(errors) // 2:][:5]
    assert all(r["var_x"] > 0 for r in rows)
    # z, roll and pitch are not estimated: said with a large variance, never 0 ("known exactly")
    assert all(min(r["var_z_roll_pitch"]) >= 1e3 for r in rows)


FAULTS = {  # what is done -> (which robots must stop, bound [s] from the fault to standing still,
    #                  stopped by fleet's zero (False) or by the base's own cmd_vel timeout (True))
    "supervisor-sigint": (IDS, 1.5, False),
    "supervisor-sigkill": (IDS, 1.5, False),  # the tracker sees its parent gone (0.2 s) and stops them all
    "tracker-sigkill": (IDS, 1.5, True),  # nothing can send zero: the bases' own cmd_vel timeout (0.5 s)
    "agent-sigkill": (["r3"], 1.5, False),  # the tracker's watchdog (0.5 s) holds r3 at zero
    "robot-killed": (["r1", "r2", "r4", "r5"], 2.5, False),  # r3's sensors go quiet: sensor_timeout_s 1 s
    "mocap-silent": (IDS, 2.5, False),  # r2 unseen for 3 s: a fault at 1 s, every robot stopped
}


@pytest.mark.parametrize("fault", list(FAULTS))
@pytest.mark.slow
def test_every_robot_stops_on_every_exit_path(tmp_path, domain_id, fault):
    data = ros2_experiment(f"stop-{fault}", domain_id, duration_s=60.0, criterion={"kind": "none"})
    cfg, logs, world = _world(tmp_path, data)
    out_dir = tmp_path / "run"
    run = start_run(cfg, out_dir)
    try:
        wait_until(lambda: moving(logs, IDS), 60, "every robot driving")
        if fault == "mocap-silent":
            _inject_bad_input(domain_id)
        at = before = time.time_ns()
        if fault == "supervisor-sigint":
            run.send_signal(signal.SIGINT)
        elif fault == "supervisor-sigkill":
            run.send_signal(signal.SIGKILL)
        elif fault == "tracker-sigkill":
            kill_group_pid(pid_of(out_dir, "tracker"))
        elif fault == "agent-sigkill":
            kill_group_pid(pid_of(out_dir, "agent-r3"))
        elif fault == "robot-killed":
            world.kill("robot-r3")
        elif fault == "mocap-silent":
            _silence("r2", 3.0, domain_id)  # returns once the mocap acknowledged it
            at = time.time_ns()
        which, bound, by_timeout = FAULTS[fault]
        stops = wait_until(lambda: all_stopped(logs, which), 15, f"{which} standing still after {fault}")
        # a base the host froze (seconds without a step of its own, under the hypervisor's steal)
        # stops late by that much whatever fleet does: each delay is the time its base ran
        delays = {rid: (row["wall_ns"] - at) / 1e9 - stalled_s(logs, rid, at, row["wall_ns"])
                  for rid, row in stops.items()}
        assert max(delays.values()) <= bound, (delays, {rid: (row["wall_ns"] - at) / 1e9 for rid, row in stops.items()})
        # stopped by fleet's zero: it reached the base within the bound; by the base's timeout: none came
        zeros = {rid: zero_since(logs, rid, before) for rid in which}
        if by_timeout:
            assert zeros == {rid: None for rid in which}, zeros
        else:
            assert all(z is not None and (z - at) / 1e9 - stalled_s(logs, rid, at, z) <= bound
                       for rid, z in zeros.items()), (zeros, before, at)
        if fault == "agent-sigkill":  # the others drive on
            assert moving(logs, [r for r in IDS if r != "r3"])
    finally:
        if run.poll() is None and fault == "agent-sigkill":  # the only fault after which the run goes on
            run.send_signal(signal.SIGINT)
        code, out = finish(run, 60)
        world.stop()
    if fault in ("robot-killed", "mocap-silent"):
        lost = "r3" if fault == "robot-killed" else "r2"
        assert code == 1, out[-2000:]
        assert f"robot {lost} lost" in out, out[-2000:]
        summary = json.loads((out_dir / "summary.json").read_text())
        assert summary["verdict"] == "failed"
    if fault == "mocap-silent":  # every kind of bad input dropped and counted, none fused
        tc = json.loads((out_dir / "summary.json").read_text())["tracker_counts"]
        for reason in ("nonfinite", "quaternion", "future", "old", "frame", "unmapped"):
            assert tc[f"ros_{reason}"] > 0, (reason, tc)


def kill_group_pid(pid: int) -> None:
    import os

    os.kill(pid, signal.SIGKILL)


def _helper(module: str, *args) -> None:
    done = subprocess.run([sys.executable, "-m", f"tests.ros2.{module}", *map(str, args)], capture_output=True,
                          text=True, timeout=60, cwd=Path(__file__).parents[2])
    assert done.returncode == 0 and "done" in done.stdout, done.stderr[-2000:]


def _inject_bad_input(domain_id: int) -> None:
    _helper("inject", "/vrpn_mocap/r2/pose", "/r2/odom", domain_id)


def _silence(body: str, seconds: float, domain_id: int) -> None:
    _helper("silence", body, seconds, domain_id)


@pytest.mark.slow
def test_ros2_traffic_never_leaves_the_machine(tmp_path, domain_id):
    """A confined ROS 2 process sends nothing on any interface but loopback (sniffed as root)."""
    if not hasattr(socket, "AF_PACKET"):
        pytest.skip("no AF_PACKET sockets here")
    try:
        sniff = socket.socket(socket.AF_PACKET, socket.SOCK_RAW, socket.ntohs(0x0003))
    except PermissionError:
        pytest.skip("sniffing needs root")
    data = ros2_experiment("confined", domain_id)
    cfg, logs, world = _world(tmp_path, data)  # five robots and the mocap, all confined
    leaked, seen = [], 0
    try:
        sniff.settimeout(0.2)
        end = time.monotonic() + 5.0
        while time.monotonic() < end:
            try:
                pkt, addr = sniff.recvfrom(65535)
            except socket.timeout:
                continue
            if addr[0] == "lo":
                seen += _is_rtps(pkt)
                continue
            if _is_rtps(pkt):
                leaked.append(addr[0])
    finally:
        sniff.close()
        world.stop()
    assert not leaked, f"RTPS packets left on {sorted(set(leaked))}"
    assert seen > 0  # and the processes did talk, on loopback


def _is_rtps(pkt: bytes) -> bool:
    """An Ethernet frame carrying UDP whose payload starts with the RTPS magic."""
    if len(pkt) < 14 + 20 + 8 + 4 or pkt[12:14] != b"\x08\x00" or pkt[14 + 9] != 17:
        return False
    ihl = (pkt[14] & 0x0F) * 4
    return pkt[14 + ihl + 8:14 + ihl + 12] == b"RTPS"
