"""fleet run end to end: recording contract, crash safety, startup failures, analysis."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest
from mcap.reader import make_reader

from fleet.analysis.plots import plot
from fleet.analysis.report import analyze
from fleet.config import resolve
from fleet.config_io import experiment_from_metadata, load_experiment
from fleet.analysis.reading import iter_messages, read_metadata
from fleet.wire import keys
from tests.integration.conftest import ROOT, fleet_run, pids_alive, small_experiment, wait_gone, write_config


def quick(tmp_path, **over):
    data = small_experiment("e2e", topology="complete", duration_s=20.0, clock={"mode": "lockstep"},
                            robots={"count": 4, "random": {"area": [-1, 1, -1, 1], "min_separation": 0.3}},
                            law={"name": "parallel-vision", "kappa": -1.0},
                            criterion={"kind": "parallel", "hold_s": 2.0, "heading_tol_deg": 5.0})  # a 2-cm tracker
    data["robots"]["random"]["heading"] = [-1.2, 1.2]
    # seed 1: of seeds 0-5 under the default tracker noise, seed 3 is the one whose heading spread
    # hovers at the 5 deg tolerance until 18.9 s (the others hold it from 2-5 s)
    data["seed"] = 1
    data.update(over)
    return write_config(tmp_path, data)


def assert_per_tick_keys_named(mcap, run: str, ids, views: bool) -> None:
    """Every key a run's messages were recorded on is one keys.per_tick names: the keys the
    tracker, the observer and the recorder declare to zenoh for cached routes (a key left out
    still arrives, on the slow path: this is what keeps the list whole)."""
    topics = {t for t, _l, _d in iter_messages(mcap) if t.startswith("fleet/")}
    named = set(keys.per_tick(run, ids, views))
    assert topics and topics <= named, sorted(topics - named)


def test_fleet_run_end_to_end_recording_follows_the_contract(tmp_path):
    cfg = quick(tmp_path)
    out = fleet_run([str(cfg), "--out", str(tmp_path / "run")], timeout=300)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "criterion  parallel: PASSED" in out.stdout
    folder = tmp_path / "run"
    mcap = folder / "run.mcap"
    assert mcap.exists() and not (folder / "run.mcap.part").exists()
    summary = json.loads((folder / "summary.json").read_text())
    ticks = summary["tracker_counts"]["ticks"]
    assert ticks == 401  # 20 s at 20 Hz, both ends
    with open(mcap, "rb") as f:
        reader = make_reader(f)
        s = reader.get_summary()
        topics = {c.topic: c for c in s.channels.values()}
        counts = s.statistics.channel_message_counts
        run = summary["run"]
        for rid in ("r1", "r2", "r3", "r4"):
            for kind in ("pose", "position", "truth"):
                ch = topics[f"fleet/{run}/robot/{rid}/{kind}"]
                assert ch.message_encoding == "json"
                assert s.schemas[ch.schema_id].encoding == "jsonschema"
                assert counts[ch.id] == ticks  # every tick recorded
            assert counts[topics[f"fleet/{run}/robot/{rid}/cmd"].id] == ticks  # one answer per tick
        # one events key per source (provenance is the key)
        for key in [f"fleet/{run}/clock", f"fleet/{run}/tracker/events", f"fleet/{run}/supervisor/events",
                    *(f"fleet/{run}/robot/{rid}/events" for rid in ("r1", "r2", "r3", "r4"))]:
            assert key in topics, key
        assert f"fleet/{run}/events" not in topics
        names = [a.name for a in reader.iter_attachments()]
        assert names == ["experiment.yaml"]
    meta = read_metadata(mcap)
    assert experiment_from_metadata(meta) == resolve(load_experiment(cfg))
    assert summary["passed"] and summary["shape"].startswith("parallel")
    assert summary["ticks_run"] == summary["ticks_recorded"] == ticks and summary["failures"] == []
    assert "401 recorded of 401 run" in out.stdout
    assert_per_tick_keys_named(mcap, run, ("r1", "r2", "r3", "r4"), views=False)
    # no secrets left behind for a local run
    assert not (folder / "secrets").exists()


@pytest.mark.slow
def test_agent_that_never_comes_up_fails_fast_naming_it(tmp_path):
    cfg = quick(tmp_path)
    t0 = time.monotonic()
    out = fleet_run([str(cfg), "--out", str(tmp_path / "run"), "--external", "r3", "--startup-timeout", "4"], timeout=60)
    assert out.returncode == 2, out.stdout + out.stderr
    assert time.monotonic() - t0 < 30
    err = out.stderr.strip().splitlines()
    assert len(err) == 1 and "r3" in err[0] and "did not come up" in err[0], out.stderr
    assert "Traceback" not in out.stderr
    pids = json.loads((tmp_path / "run" / "pids.json").read_text())
    assert wait_gone(pids.values(), 10) == []
    assert not (tmp_path / "run" / "secrets").exists()  # a failed start leaves no credentials


def test_bad_config_exits_2_before_starting_anything(tmp_path):
    data = small_experiment("bad", law={"name": "circular-vision", "kappa": -0.1, "omega0": 0.2})
    cfg = write_config(tmp_path, data)
    out = fleet_run([str(cfg), "--out", str(tmp_path / "run")], timeout=60)
    assert out.returncode == 2 and "kappa must have the sign of omega0" in out.stderr and str(cfg) in out.stderr
    assert not (tmp_path / "run").exists()


def _start(tmp_path, cfg, *flags):
    return subprocess.Popen([sys.executable, "-m", "fleet", "run", str(cfg), "--out", str(tmp_path / "run"), *flags],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _wait_line(proc, needle, timeout_s=60):
    end = time.monotonic() + timeout_s
    lines = []
    for line in proc.stdout:
        lines.append(line)
        if needle in line or time.monotonic() > end:
            break
    return "".join(lines)


def _realtime(tmp_path):
    return quick(tmp_path, duration_s=120.0, clock={"mode": "realtime", "time_scale": 1.0}, criterion={"kind": "none"})


def _interrupt(proc, *needles) -> tuple[str, float]:
    """SIGINT the supervisor once it has printed each needle in turn: the rest of its output,
    and when the signal was sent (time.monotonic)."""
    try:
        for needle in needles:
            text = _wait_line(proc, needle)
            assert needle in text, text
        sent = time.monotonic()
        proc.send_signal(signal.SIGINT)
        return proc.communicate(timeout=60)[0], sent
    finally:
        if proc.poll() is None:
            proc.kill()


def test_sigint_finishes_the_file_and_leaves_no_child(tmp_path):
    proc = _start(tmp_path, _realtime(tmp_path))
    rest, _sent = _interrupt(proc, "are alive", "t=")  # progress: data is flowing
    assert proc.returncode == 130, rest
    folder = tmp_path / "run"
    with open(folder / "run.mcap", "rb") as f:
        assert make_reader(f).get_summary().statistics.message_count > 0  # finished, indexed
    pids = json.loads((folder / "pids.json").read_text())
    assert pids_alive(pids.values()) == []
    assert not (folder / "secrets").exists()  # removed on this exit path too


def test_sigint_while_the_processes_start_stops_the_run_then_not_after_its_first_ticks(tmp_path):
    """A Ctrl-C during start-up is acted on at once, not only once every process is alive
    (which once let 51 ticks be recorded). r3 is started on 'another host' that never comes: the supervisor waits
    for it, is interrupted, and stops at once, 130, no tick run and no child left."""
    proc = _start(tmp_path, quick(tmp_path), "--external", "r3", "--startup-timeout", "120")
    rest, t0 = _interrupt(proc, "start these on their hosts")
    assert proc.returncode == 130, rest
    assert time.monotonic() - t0 < 20  # not the 120 s start-up deadline
    assert "interrupted while the processes started" in rest and "Traceback" not in rest
    folder = tmp_path / "run"
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["verdict"] == "interrupted" and not summary.get("ticks_recorded")
    assert pids_alive(json.loads((folder / "pids.json").read_text()).values()) == []


def _kill_mid_run(tmp_path, victim: str):
    """Start a realtime run, SIGKILL `victim` (the supervisor, or a child by its pids.json
    name) once the progress line passed t = 6 s; return (process, folder, t shown, pids)."""
    proc = _start(tmp_path, _realtime(tmp_path))
    folder = tmp_path / "run"
    try:
        assert "are alive" in _wait_line(proc, "are alive")
        last = ""
        for line in proc.stdout:  # progress lines every 5 s when not a terminal
            if line.startswith("t="):
                last = line
                if float(line.split("t=")[1].split("/")[0]) > 6:
                    break
        pids = json.loads((folder / "pids.json").read_text())
        os.kill(proc.pid if victim == "supervisor" else pids[victim], signal.SIGKILL)
        if victim == "supervisor":
            proc.wait()
    except BaseException:
        proc.kill()
        raise
    return proc, folder, float(last.split("t=")[1].split("/")[0]), pids


@pytest.mark.slow
def test_sigkill_of_the_supervisor_leaves_a_closed_recording_and_no_orphans(tmp_path):
    """The recorder is a process of its own: the supervisor's death ends its input, and it
    closes the file with everything it had (no recover needed)."""
    _proc, folder, shown_t, pids = _kill_mid_run(tmp_path, "supervisor")
    assert "recorder" in pids
    assert wait_gone(pids.values(), 15) == []  # children notice the parent is gone and leave
    assert (folder / "run.mcap").exists() and not (folder / "run.mcap.part").exists()
    truth_t = [json.loads(d)["t"] for topic, _t, d in iter_messages(folder / "run.mcap") if topic.endswith("/truth")]
    assert max(truth_t) >= shown_t - 1.0  # all but at most the last second before the kill
    with open(folder / "run.mcap", "rb") as f:  # finished: summary, index and valid CRCs
        assert make_reader(f, validate_crcs=True).get_summary().statistics.message_count > 0
    assert analyze(folder / "run.mcap")["samples"] > 100
    assert not (folder / "summary.json").exists()  # nobody judged the run: no verdict claims it
    # the killed run's secrets are still there: the next run into the folder must not reuse them
    assert (folder / "secrets").exists()
    again = fleet_run([str(_realtime(tmp_path)), "--out", str(folder)], timeout=60)
    assert again.returncode == 2 and "already holds a run" in again.stderr, again.stderr
    assert len(again.stderr.strip().splitlines()) == 1 and "Traceback" not in again.stderr


@pytest.mark.slow
def test_sigkill_of_the_recorder_fails_the_run_and_leaves_a_recoverable_file(tmp_path):
    proc, folder, shown_t, pids = _kill_mid_run(tmp_path, "recorder")
    try:
        rest = proc.communicate(timeout=60)[0]
    finally:
        proc.kill()
    assert proc.returncode == 1, rest
    s = json.loads((folder / "summary.json").read_text())
    assert s["reason"] == "recorder-died" and s["passed"] is False
    assert any("recorder" in f for f in s["failures"]), s["failures"]
    assert "verdict    FAILED" in rest
    assert pids_alive(pids.values()) == []
    part = folder / "run.mcap.part"
    assert part.exists() and not (folder / "run.mcap").exists()
    out = subprocess.run([sys.executable, "-m", "fleet", "recover", str(part), "--out", str(folder / "rec.mcap")],
                         capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    truth_t = [json.loads(d)["t"] for topic, _t, d in iter_messages(folder / "rec.mcap") if topic.endswith("/truth")]
    assert max(truth_t) >= shown_t - 1.0  # crash-safe: flushed every 0.5 s
    assert analyze(folder / "rec.mcap")["samples"] > 100


@pytest.mark.slow
def test_analyze_same_schema_for_sim_and_run_and_plots(tmp_path):
    cfg = quick(tmp_path)
    assert fleet_run([str(cfg), "--out", str(tmp_path / "run"), "--quiet"]).returncode == 0
    sim = subprocess.run([sys.executable, "-m", "fleet", "sim", str(cfg), "--out", str(tmp_path / "sim.mcap")],
                         capture_output=True, text=True, cwd=ROOT)
    assert sim.returncode == 0, sim.stderr
    a, b = analyze(tmp_path / "run" / "run.mcap"), analyze(tmp_path / "sim.mcap")
    assert set(a) == set(b) and set(a["final"]) == set(b["final"])
    for path in (tmp_path / "run" / "run.mcap", tmp_path / "sim.mcap"):  # both Foxglove-ready, sim-time timeline
        with open(path, "rb") as f:
            summary = make_reader(f, validate_crcs=True).get_summary()
        schemas = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
        assert {schemas["/tf"], schemas["/scene"], schemas["/log"]} == {
            "foxglove.FrameTransforms", "foxglove.SceneUpdate", "foxglove.Log"}, path
        st = summary.statistics
        assert (st.message_end_time - st.message_start_time) / 1e9 == pytest.approx(20.0, abs=0.06), path
    files = plot(tmp_path / "sim.mcap", tmp_path / "plots")
    assert len(files) == 3 and all(p.stat().st_size > 10_000 for p in files)
    out = subprocess.run([sys.executable, "-m", "fleet", "analyze", "--compare", str(tmp_path / "sim.mcap"),
                          str(tmp_path / "run" / "run.mcap"), "--plots", str(tmp_path / "cmp")],
                         capture_output=True, text=True, cwd=ROOT)
    cmp = list((tmp_path / "cmp").glob("compare-*-vs-*.png"))
    assert out.returncode == 0 and len(cmp) == 1 and cmp[0].stat().st_size > 10_000
    js = subprocess.run([sys.executable, "-m", "fleet", "analyze", str(tmp_path / "sim.mcap"), "--json", "--no-plots"],
                        capture_output=True, text=True, cwd=ROOT)
    assert json.loads(js.stdout)["passed"] is True


@pytest.mark.slow
def test_lockstep_same_seed_gives_byte_identical_truth_over_either_transport(tmp_path):
    # noise on: camera, dropouts, odometry; the second run sends each robot one view a tick
    # instead of its pose and its neighbours' positions: the agents see the same, so do as much
    (tmp_path / "v").mkdir()
    cfgs = [quick(tmp_path, duration_s=10.0),
            quick(tmp_path / "v", duration_s=10.0, tracker={"pose_hz": 20.0, "transport": "view"})]
    truths = []
    for k in range(2):
        assert fleet_run([str(cfgs[k]), "--out", str(tmp_path / f"run{k}"), "--quiet"]).returncode == 0
        rows = sorted((topic.split("/")[-2], data) for topic, _t, data in iter_messages(tmp_path / f"run{k}" / "run.mcap")
                      if topic.endswith("/truth"))
        truths.append(rows)
    assert len(truths[0]) == 4 * 201
    assert truths[0] == truths[1]
    views = [t for t, _lt, _d in iter_messages(tmp_path / "run1" / "run.mcap") if t.endswith("/view")]
    assert len(views) == 4 * 201 and not any(t.endswith("/position") for t, _l, _d in
                                             iter_messages(tmp_path / "run1" / "run.mcap"))
    run = json.loads((tmp_path / "run1" / "summary.json").read_text())["run"]
    assert_per_tick_keys_named(tmp_path / "run1" / "run.mcap", run, ("r1", "r2", "r3", "r4"), views=True)


@pytest.mark.slow
def test_lockstep_through_relay_routers_gives_the_same_truth_as_one_router(tmp_path):
    """The mesh for runs beyond one router's sessions (--relays): the agents dial relay routers
    that dial the main one. Lockstep is deterministic, so the ground truth must not change."""
    cfg = quick(tmp_path, duration_s=8.0)
    truths = []
    for k, extra in enumerate((["--relays", "0"], ["--relays", "2", "--tls"], ["--relays", "2"])):
        out = fleet_run([str(cfg), "--out", str(tmp_path / f"run{k}"), *extra])
        assert out.returncode == 0, out.stdout + out.stderr
        truths.append(sorted((topic.split("/")[-2], data) for topic, _t, data in
                             iter_messages(tmp_path / f"run{k}" / "run.mcap") if topic.endswith("/truth")))
    assert len(truths[0]) == 4 * 161 and truths[0] == truths[1] == truths[2]  # usrpwd and mutual TLS
    assert "2 relay routers for the agents" in out.stdout
    assert len(json.loads((tmp_path / "run1" / "run.json").read_text())["relays"]) == 2
    pids = json.loads((tmp_path / "run1" / "pids.json").read_text())
    assert {"router", "router-relay-0", "router-relay-1"} <= set(pids)


@pytest.mark.slow
def test_an_agent_dying_mid_run_makes_the_run_fail_with_exit_1(tmp_path):
    cfg = quick(tmp_path, duration_s=15.0, clock={"mode": "realtime", "time_scale": 1.0}, criterion={"kind": "none"})
    proc = _start(tmp_path, cfg)
    try:
        assert "are alive" in _wait_line(proc, "are alive")
        assert "t=" in _wait_line(proc, "t=")  # ticks (and so commands) are flowing
        pids = json.loads((tmp_path / "run" / "pids.json").read_text())
        os.kill(pids["agent-r2"], signal.SIGKILL)
        rest, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 1, rest
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["died"] == {"agent-r2": -9}
    assert summary["tracker_counts"]["watchdog_stops"] >= 1
    # one verdict everywhere, and the dead robot's ticks are missing commands
    assert summary["passed"] is False and summary["verdict"] == "failed" and "verdict    FAILED" in rest
    assert "agent-r2 exited with code -9" in summary["failures"]
    assert summary["tracker_counts"]["cmd_missing"] >= 100  # r2 had none for ~10 s at 20 Hz
    # and that many stale ticks alone fail a realtime run (clock.max_missed_frac, 2 %)
    assert summary["missed_frac"] > 0.02
    assert any("steered by a stale command" in f for f in summary["failures"]), summary["failures"]
    # the survivors' last words reach the recording in realtime too
    from fleet.analysis.reading import iter_messages
    last = {}
    for topic, _t, data in iter_messages(tmp_path / "run" / "run.mcap"):
        if topic.endswith("/events") and "/robot/" in topic:
            last[topic.split("/")[-2]] = json.loads(data)["kind"]
    survivors = [rid for rid in summary["robots"] if rid != "r2"]
    assert {rid: last.get(rid) for rid in survivors} == dict.fromkeys(survivors, "stopped"), last


def test_a_planted_secrets_folder_is_refused_before_anything_starts(tmp_path):
    cfg = quick(tmp_path)
    folder = tmp_path / "run"
    planted = folder / "secrets"
    planted.mkdir(parents=True)
    planted.chmod(0o777)
    (planted / "router-users.txt").write_text("robot-r1:known\nsupervisor:known\n")
    (planted / "robot-r1.cred.json").write_text('{"user": "robot-r1", "password": "known"}')
    out = fleet_run([str(cfg), "--out", str(folder)], timeout=60)
    assert out.returncode == 2 and "already holds a run (secrets)" in out.stderr, out.stderr
    assert len(out.stderr.strip().splitlines()) == 1 and "Traceback" not in out.stderr
    assert not (folder / "logs").exists()
    # the router alone refuses a folder anyone could have written
    router = subprocess.run([sys.executable, "-m", "fleet", "router", str(cfg), "--run", "x", "--secrets",
                             str(planted), "--listen", "tcp/127.0.0.1:0"], capture_output=True, text=True,
                            cwd=ROOT, timeout=60)
    assert router.returncode == 2 and "not private" in router.stderr and "Traceback" not in router.stderr
    # a dictionary planted alone: a clean refusal too, not a FileNotFoundError
    (planted / "robot-r1.cred.json").unlink()
    out = fleet_run([str(cfg), "--out", str(folder)], timeout=60)
    assert out.returncode == 2 and "Traceback" not in out.stderr


@pytest.mark.slow
def test_a_folder_that_holds_a_run_is_refused(tmp_path):
    cfg = quick(tmp_path, duration_s=3.0, criterion={"kind": "none"})
    folder = tmp_path / "run"
    assert fleet_run([str(cfg), "--out", str(folder), "--quiet"]).returncode == 0
    out = fleet_run([str(cfg), "--out", str(folder)], timeout=60)
    assert out.returncode == 2 and "already holds a run" in out.stderr and "summary.json" in out.stderr
    empty = tmp_path / "empty"
    empty.mkdir()
    assert fleet_run([str(cfg), "--out", str(empty), "--quiet"]).returncode == 0  # an empty folder is fine


@pytest.mark.slow
def test_a_realtime_run_that_cannot_keep_up_says_so_and_fails(tmp_path):
    # 2000 ticks at 1000x real time are 0.1 s of wall time; the tracker's own work for them
    # (>= 1 ms a tick: physics, EKF, 13 messages) is seconds, far beyond the 0.5 s bound
    cfg = quick(tmp_path, duration_s=100.0, clock={"mode": "realtime", "time_scale": 1000.0, "max_lag_s": 0.5},
                criterion={"kind": "none"})
    out = fleet_run([str(cfg), "--out", str(tmp_path / "run")], timeout=120)
    assert out.returncode == 1, out.stdout + out.stderr
    assert "FAILED     not real time: the tracker fell" in out.stdout
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["tracker_counts"]["lag_ms_max"] > 500 and summary["tracker_counts"]["ticks_overrun"] > 0
    assert any("behind the wall clock" in f for f in summary["failures"])


@pytest.mark.slow
def test_an_external_tracker_killed_mid_run_ends_the_run_failed_instead_of_hanging(tmp_path):
    """A tracker on another host (--external tracker) is seen only by its token. SIGKILLed, it
    sends no 'finished' event; the supervisor must notice the token is gone, end the run and
    fail it, saying why."""
    cfg = quick(tmp_path, duration_s=600.0, clock={"mode": "realtime", "time_scale": 1.0}, criterion={"kind": "none"})
    folder = tmp_path / "run"
    sup = subprocess.Popen([sys.executable, "-m", "fleet", "run", str(cfg), "--out", str(folder), "--external",
                            "tracker"], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    tracker = None
    try:
        lines = []
        for line in sup.stdout:  # the command for the tracker's host, then the start of the run
            lines.append(line)
            if line.strip().startswith("fleet tracker"):
                tracker = subprocess.Popen([sys.executable, "-m", "fleet", *line.split()[1:]], cwd=ROOT)
            if "are alive" in line:
                break
        assert tracker is not None and "are alive" in lines[-1], "".join(lines)
        for line in sup.stdout:
            lines.append(line)
            if "t=" in line:  # ticks flowing: the tracker is running the experiment
                break
        tracker.kill()
        tracker.wait()
        t0 = time.monotonic()
        rest, _ = sup.communicate(timeout=120)
        assert sup.returncode == 1, "".join(lines) + rest
        assert time.monotonic() - t0 < 60
        summary = json.loads((folder / "summary.json").read_text())
        assert any("token went away" in f for f in summary["faults"]), summary["faults"]
        assert "FAILED" in rest and "tick count never arrived" in rest, rest
    finally:
        for p in (sup, tracker):
            if p is not None and p.poll() is None:
                p.kill()
                p.wait()


def test_an_impossible_out_is_exit_2_one_line(tmp_path):
    out = fleet_run([str(quick(tmp_path)), "--out", "/proc/fleet-cannot/run"], timeout=60)
    assert out.returncode == 2, out.stdout + out.stderr
    assert "Traceback" not in out.stderr and len(out.stderr.strip().splitlines()) == 1, out.stderr
    assert "--out /proc/fleet-cannot/run: cannot write the run folder" in out.stderr


@pytest.mark.slow
def test_recover_refuses_to_write_over_its_input_and_keeps_it(tmp_path):
    import subprocess
    import sys

    folder = tmp_path / "run"
    assert fleet_run([str(quick(tmp_path, duration_s=3.0, criterion={"kind": "none"})), "--out", str(folder)],
                     timeout=120).returncode == 0
    src = folder / "run.mcap"
    before = src.read_bytes()
    run = lambda *a: subprocess.run([sys.executable, "-m", "fleet", "recover", *a], capture_output=True, text=True,
                                    cwd=ROOT, timeout=60)
    out = run(str(src), "--out", str(src))
    assert out.returncode == 2 and "is the file being recovered" in out.stderr and "Traceback" not in out.stderr
    assert src.read_bytes() == before
    out = run(str(src), "--out", str(tmp_path / "no-such-dir" / "x.mcap"))
    assert out.returncode == 2 and "cannot write there" in out.stderr
    assert list(tmp_path.glob("**/.*.recovering")) == []
    out = run(str(src), "--out", str(tmp_path / "r.mcap"))
    assert out.returncode == 0 and (tmp_path / "r.mcap").stat().st_size > 1000


@pytest.mark.skipif(os.geteuid() != 0, reason="mounting a small tmpfs to fill needs root (CI runs as root)")
@pytest.mark.slow
def test_a_full_disk_ends_the_run_with_one_line_and_a_summary(tmp_path):
    import subprocess

    mnt = tmp_path / "small"
    mnt.mkdir()
    # the recorder keeps 2 MiB free to close the file: this leaves it ~300 KiB to fill
    subprocess.run(["mount", "-t", "tmpfs", "-o", "size=2400k", "tmpfs", str(mnt)], check=True)
    try:
        out = fleet_run([str(quick(tmp_path, duration_s=60.0, criterion={"kind": "none"})), "--out",
                         str(mnt / "run")], timeout=180)
        assert out.returncode == 1, out.stdout + out.stderr
        assert "Traceback" not in out.stdout + out.stderr
        assert "FAILED     the disk filled under" in out.stdout and "verdict    FAILED" in out.stdout
        s = json.loads((mnt / "run" / "summary.json").read_text())
        assert s["passed"] is False and any(f.startswith("the disk filled") for f in s["failures"])
        assert not (mnt / "run" / "secrets").exists()
    finally:
        subprocess.run(["umount", "-l", str(mnt)], check=False)
