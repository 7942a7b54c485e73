"""No participant can end, silence or falsify a run (docs/design.md, Trust), with the real
processes: a real `fleet run`, and a hostile client holding a robot's credentials from the
run's own secrets folder."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import zenoh

from fleet.analysis.reading import iter_messages
from fleet.wire import acl, keys, transport
from fleet.wire.messages import Cmd, Pose, Position, encode
from tests.integration.conftest import (ROOT, Collector, remove_socket, small_experiment, unix_endpoint, wait_gone,
                                        write_config)


def wait_file(path: Path, timeout_s: float, proc: subprocess.Popen) -> bool:
    """Poll for a file the supervisor writes (a file has no event to wait on)."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if path.exists() and path.stat().st_size > 0:
            return True
        if proc.poll() is not None:
            return False
        threading.Event().wait(0.05)
    return False


class Run:
    """A `fleet run` in the background on a unix socket, and sessions as its participants."""

    def __init__(self, tmp_path: Path, name: str, *extra: str, **over):
        data = small_experiment(name, topology="complete", duration_s=40.0, clock={"mode": "lockstep"},
                                robots={"count": 3, "radius": 0.0,  # point robots, as small_experiment's
                                        "random": {"area": [-1, 1, -1, 1], "min_separation": 0.3}})
        data.update(over)
        self.cfg = write_config(tmp_path, data)
        self.folder = tmp_path / "run"
        self.endpoint = unix_endpoint()
        self.proc = subprocess.Popen([sys.executable, "-m", "fleet", "run", str(self.cfg), "--out", str(self.folder),
                                      "--listen", self.endpoint, *extra], cwd=ROOT, stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, text=True)
        self.sessions: list[zenoh.Session] = []
        self.out = self.err = ""
        assert wait_file(self.folder / "run.json", 30, self.proc), self.finish(5)
        self.run = json.loads((self.folder / "run.json").read_text())["run"]

    def open_as(self, user: str) -> zenoh.Session:
        creds = acl.read_credentials(self.folder / "secrets" / f"{user}.cred.json")
        s = zenoh.open(transport.client_config([self.endpoint], creds))
        self.sessions.append(s)
        return s

    def pids(self) -> dict[str, int]:
        assert wait_file(self.folder / "pids.json", 30, self.proc)
        return json.loads((self.folder / "pids.json").read_text())

    def close_sessions(self) -> None:
        for s in self.sessions:
            s.close()
        self.sessions.clear()

    def finish(self, timeout=240) -> str:
        self.close_sessions()
        try:
            self.out, self.err = self.proc.communicate(timeout=timeout)
        finally:
            if self.proc.poll() is None:
                self.proc.kill()
                self.proc.communicate()
            remove_socket(self.endpoint)
        return self.out + self.err

    def summary(self) -> dict:
        return json.loads((self.folder / "summary.json").read_text())

    def topics(self) -> dict[str, list[bytes]]:
        by: dict[str, list[bytes]] = {}
        for topic, _t, data in iter_messages(self.folder / "run.mcap"):
            by.setdefault(topic, []).append(data)
        return by


@pytest.fixture
def runs():
    started: list[Run] = []
    yield started
    for r in started:
        if r.proc.poll() is None:
            r.proc.kill()
            r.finish(10)


def wait_poses(session: zenoh.Session, run: str, rid: str, n: int) -> Collector:
    poses = Collector()
    session.declare_subscriber(keys.pose(run, rid), poses)
    assert poses.wait(lambda it: len(it) >= n, 60)
    return poses


@pytest.mark.slow
def test_a_robot_cannot_end_silence_or_falsify_the_recording(tmp_path, runs):
    r = Run(tmp_path, "forge")
    runs.append(r)
    evil = r.open_as(acl.robot_user("r1"))
    wait_poses(evil, r.run, "r1", 5)
    own = keys.robot_events(r.run, "r1")
    forged = [b"[1, 2, 3]", b"\xff\xfe not json {", b'{"source": "tracker", "kind": "finished"}',
              b'{"source": "tracker", "kind": "counts", "counts": {"ticks": 424242}}',
              b'{"source": "agent/r2", "kind": "counts", "counts": {"commands": 999999}}',
              b"[" * 8000]  # nesting past json.loads' recursion limit, under the 8 KiB events cap
    pace = threading.Event()
    for key in (own, keys.tracker_events(r.run), keys.supervisor_events(r.run), f"fleet/{r.run}/events"):
        for payload in forged:
            evil.put(key, payload)
            pace.wait(1 / 15)  # the sender's rate, under the router's 20 Hz cap (not a synchronisation)
    big = b'{"source": "x", "kind": "warning", "detail": "' + b"A" * 1_000_000 + b'"}'
    for _ in range(50):  # 50 MB at the router: its size cap drops every one
        evil.put(own, big)
    for k in range(200):  # a burst on its own key: the router's rate cap thins it
        evil.put(own, encode_event(k))
    r.finish()
    assert r.proc.returncode == 0, r.out + r.err
    s = r.summary()
    assert s["passed"] is True and s["verdict"] == "passed" and s["exit_code"] == 0
    # the run went its full length, recorded every tick, and kept the tracker's own counts
    assert s["ticks_run"] == s["ticks_recorded"] == 801 and s["failures"] == []
    assert s["tracker_counts"]["ticks"] == 801
    assert s["agent_counts"]["r2"]["commands"] != 999999
    assert s["t_end"] == pytest.approx(40.0)
    assert (r.folder / "run.mcap").stat().st_size < 5_000_000
    topics = r.topics()
    # what the ACL let through is recorded as it came (forensics), and never trusted
    for payload in forged:
        assert payload in topics[own]
    assert s["malformed_by_key"][own] == 3  # the list, the junk and the nesting: decoded, refused, counted
    assert not any(len(p) > 10_000 for p in topics[own])
    assert len(topics[own]) < 100  # 205 small puts in well under a second, capped at 20 Hz
    # no one else's key carried the forgeries
    assert f"fleet/{r.run}/events" not in topics
    finished = [json.loads(p) for p in topics[keys.tracker_events(r.run)] if b'"finished"' in p]
    assert len(finished) == 1 and finished[0]["counts"]["ticks"] == 801
    assert all(b"424242" not in p for p in topics[keys.tracker_events(r.run)])
    out = subprocess.run([sys.executable, "-m", "fleet", "analyze", str(r.folder / "run.mcap"), "--no-plots"],
                         capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert out.returncode == 0 and "Traceback" not in out.stderr, out.stderr


def encode_event(k: int) -> bytes:
    return json.dumps({"source": "agent/r1", "kind": "warning", "detail": f"burst {k}"}).encode()


@pytest.mark.slow
def test_a_command_from_the_future_does_not_disable_the_watchdog(tmp_path, runs):
    r = Run(tmp_path, "future", duration_s=30.0)
    runs.append(r)
    evil = r.open_as(acl.robot_user("r1"))
    poses = wait_poses(evil, r.run, "r1", 20)
    os.kill(r.pids()["agent-r1"], signal.SIGKILL)
    pub = evil.declare_publisher(keys.cmd(r.run, "r1"))
    for _ in range(20):  # a pair per tick, as the robot's poses keep coming
        n = len(poses.items)
        assert poses.wait(lambda it, n=n: len(it) > n, 30)
        pub.put(b'{"t": 1e308, "seq": 0, "v": 0.2, "omega": 1.5}')
        pub.put(encode(Cmd(t=1e9, seq=10**9, v=0.2, omega=1.5)))
    r.finish()
    assert r.proc.returncode == 1  # an agent died: the run fails, and says so
    s = r.summary()
    # the router's cap on a cmd key (one put per 50 us) drops some of the pairs' second puts,
    # more on a loaded machine (33 of 40 passed it unloaded, 18 beside a CPU hog): every one
    # that passed, as the recording has it, reached the tracker and was refused as future
    topics = r.topics()  # the recording, read once
    forged = [c for c in topics[keys.cmd(r.run, "r1")] if json.loads(c)["t"] >= 1e9]
    assert s["tracker_counts"]["cmd_future"] == len(forged) >= 10, (s["tracker_counts"], len(forged))
    truth = [json.loads(p) for p in topics[keys.truth(r.run, "r1")]]
    assert truth[-1]["v"] == 0.0 and truth[-1]["omega"] == 0.0  # stopped by the watchdog
    assert sum(m["v"] == 0.0 for m in truth) > len(truth) / 3  # and stayed stopped


def lone_agent(stack):
    """Agent r1 as a real process, with its config served; this test plays the tracker.
    (config service, tracker session, collector of r1's commands)."""
    from fleet.config_io import load_experiment
    from fleet.run.config_service import ConfigService

    sup = stack.open("supervisor")
    svc = ConfigService(sup, load_experiment(stack.config), "it")
    stack.start("agent-r1", "agents", "--run", "it", "--id", "r1", "--credentials", str(stack.cred("robot-r1")),
                "--connect", stack.endpoint)
    tr = stack.open("tracker")
    tokens = Collector()
    tr.liveliness().declare_subscriber(keys.alive("it", "r1"), tokens, history=True)
    assert tokens.wait(lambda it: len(it) >= 1, 20), stack.logs()
    cmds = Collector()
    tr.declare_subscriber(keys.cmd("it", "r1"), cmds)
    return svc, tr, cmds


def test_an_agent_refuses_a_pose_from_the_future(stack):
    svc, tr, cmds = lone_agent(stack)
    pose = tr.declare_publisher(keys.pose("it", "r1"))
    pos = {j: tr.declare_publisher(keys.position("it", j)) for j in ("r2", "r5")}

    def tick(seq, t):
        for j, p in pos.items():
            p.put(encode(Position(seq=seq, t=t, x=1.0 if j == "r2" else -1.0, y=0.5)))
        pose.put(encode(Pose(seq=seq, t=t, x=0.0, y=0.0, theta=0.0)))

    tick(0, 0.0)
    assert cmds.wait(lambda it: len(it) >= 1, 10), stack.logs()
    tick(1, 1e308)  # far in the future, and not this tick's stamp
    tick(10**12, 10**12 * 0.05)  # consistent with its tick, but after the run's end
    tick(2, 0.1)  # a barrier: the next real tick is answered
    assert cmds.wait(lambda it: any(json.loads(p)["seq"] == 2 for _k, p in it), 10), stack.logs()
    assert all(json.loads(p)["t"] <= 30.0 for _k, p in cmds.items)
    svc.close()


def observe_ticks(r: Run, t_min: float) -> None:
    s = r.open_as(acl.robot_user("r1"))
    poses = Collector()
    s.declare_subscriber(keys.pose(r.run, "r1"), poses)
    assert poses.wait(lambda it: any(json.loads(p)["t"] >= t_min for _k, p in it), 60)
    r.close_sessions()


def kill_router(r: Run) -> None:
    os.kill(r.pids()["router"], signal.SIGKILL)


@pytest.mark.slow
def test_lockstep_router_killed_and_restarted_waits_and_records_every_tick(tmp_path, runs):
    r = Run(tmp_path, "rlock", duration_s=30.0)
    runs.append(r)
    observe_ticks(r, 3.0)
    kill_router(r)
    r.finish()
    assert r.proc.returncode == 0, r.out + r.err
    assert "the router died" in r.out and "restarting it" in r.out
    s = r.summary()
    assert s["router_restarts"] == 1 and s["ticks_run"] == s["ticks_recorded"] == 601, s
    assert s["t_end"] == pytest.approx(30.0)
    # a replayed tick is recorded with the very bytes of its first publication
    by_tick: dict[tuple[str, bytes], set[bytes]] = {}
    for topic, payloads in r.topics().items():
        if topic.endswith("/truth"):
            for p in payloads:
                by_tick.setdefault((topic, json.loads(p)["t"]), set()).add(p)
    assert all(len(v) == 1 for v in by_tick.values()), [k for k, v in by_tick.items() if len(v) > 1][:5]


@pytest.mark.slow
def test_lockstep_router_killed_without_restart_fails_saying_so(tmp_path, runs):
    r = Run(tmp_path, "rdead", "--router-restarts", "0", duration_s=30.0)
    runs.append(r)
    observe_ticks(r, 3.0)
    kill_router(r)
    r.finish(120)
    assert r.proc.returncode == 1, r.out + r.err
    assert "router died" in r.out and "FAILED" in r.out and "verdict    FAILED" in r.out
    s = r.summary()
    assert "router died" in s["failures"]
    assert s["passed"] is False and s["verdict"] == "failed" and s["exit_code"] == 1
    assert not (r.folder / "secrets").exists()
    assert wait_gone(r.pids().values(), 15) == []


@pytest.mark.parametrize("restarts", ["1", "0"])
@pytest.mark.slow
def test_realtime_router_killed_fails_with_the_count_of_ticks_missed(tmp_path, runs, restarts):
    r = Run(tmp_path, f"rrt{restarts}", "--router-restarts", restarts, duration_s=20.0,
            clock={"mode": "realtime", "time_scale": 2.0})
    runs.append(r)
    observe_ticks(r, 3.0)
    kill_router(r)
    r.finish(120)
    assert r.proc.returncode == 1, r.out + r.err
    s = r.summary()
    # one verdict: the file a script reads says what the console and the exit code say
    assert s["passed"] is False and s["verdict"] == "failed" and "verdict    FAILED" in r.out
    # with a restart, every robot alive at the start that had no command during the outage is
    # counted (without one the run ends with the router, possibly before the tracker's next tick)
    if restarts == "1":
        assert s["tracker_counts"]["cmd_missing"] > 0
    if (r.folder / "run.mcap").exists():
        out = subprocess.run([sys.executable, "-m", "fleet", "analyze", str(r.folder / "run.mcap"), "--no-plots"],
                             capture_output=True, text=True, cwd=ROOT, timeout=120)
        # FAILED, or INCOMPLETE where the router died for good before the supervisor's last word
        # could reach the file (then the file does not hold the run's end)
        assert out.returncode == 1 and ("verdict    FAILED" in out.stdout or "verdict    INCOMPLETE" in out.stdout), \
            out.stdout + out.stderr
        if restarts == "1":
            assert "hole(s) in its timeline" in out.stdout, out.stdout
    if restarts == "1":
        missing = [f for f in s["failures"] if f.startswith("the recording misses")]
        assert missing, s["failures"]
        assert s["ticks_recorded"] < s["ticks_run"] == 401
        assert f"misses {s['ticks_run'] - s['ticks_recorded']} of the 401 ticks" in r.out
    else:
        assert "router died" in s["failures"]


def test_idle_unauthenticated_sockets_do_not_lock_clients_out(tmp_path):
    import socket

    from tests.integration.conftest import Stack

    cfg = write_config(tmp_path, small_experiment())
    stack = Stack(tmp_path, cfg, "it")
    stack.endpoint = "tcp/127.0.0.1:0"
    stack.start_router()
    try:
        host, port = stack.locators[0].split("/", 1)[1].rsplit(":", 1)
        stack.endpoint = stack.locators[0]
        held: list[socket.socket] = []
        stop = threading.Event()

        def hold():  # 200 idle sockets, each reopened as soon as the router drops it
            while not stop.is_set():
                for s in list(held):
                    try:
                        if s.recv(1, socket.MSG_DONTWAIT | socket.MSG_PEEK) == b"":
                            held.remove(s)
                            s.close()
                    except BlockingIOError:
                        pass
                    except OSError:
                        held.remove(s)
                while len(held) < 200 and not stop.is_set():
                    held.append(socket.create_connection((host, int(port))))
                stop.wait(0.05)

        th = threading.Thread(target=hold, daemon=True)
        th.start()
        try:
            for _ in range(3):
                while len(held) < 200:
                    stop.wait(0.01)
                t0 = time.monotonic()
                s = stack.open("supervisor", timeout_ms=5000)  # raises if it cannot get in
                assert time.monotonic() - t0 < 5.0
                s.close()
                stack.sessions.remove(s)
        finally:
            stop.set()
            th.join(5)
            for s in held:
                s.close()
    finally:
        stack.close()


def test_a_client_gets_in_while_the_half_open_links_are_at_their_cap(tmp_path):
    """1000 idle sockets fill the router's accept_pending: zenoh then refuses every new link at
    once until they time out (3 s). A client must still get in within its connect timeout
    (measured: 3.2-4.1 s, or 7.4-7.7 s about half the time, of 15 s: bench/halfopen.py)."""
    import socket

    from fleet.wire import transport
    from tests.integration.conftest import Stack

    cfg = write_config(tmp_path, small_experiment())
    stack = Stack(tmp_path, cfg, "it")
    stack.endpoint = "tcp/127.0.0.1:0"
    stack.start_router()
    idle: list[socket.socket] = []
    try:
        host, port = stack.locators[0].split("/", 1)[1].rsplit(":", 1)
        stack.endpoint = stack.locators[0]
        for _ in range(transport.ACCEPT_PENDING):
            idle.append(socket.create_connection((host, int(port))))
        s = stack.open("supervisor", timeout_ms=transport.CONNECT_TIMEOUT_MS)  # raises unless it gets in
        s.close()
        stack.sessions.remove(s)
    finally:
        for sock in idle:
            sock.close()
        stack.close()


@pytest.mark.slow
def test_lockstep_relay_killed_and_restarted_records_every_tick(tmp_path, runs):
    """A mesh (--relays 2): robots behind two relay routers. A relay that dies is restarted on
    its endpoint like the main router; its robots (r1 and r3) reconnect and answer again, and the
    recording misses no tick. The tracker keeps its link (unlike a main router's death), sees
    the relay's robots go, and waits for them (clock.rejoin_s) instead of stepping without
    them: the tick is replayed and no command is missing. (Stepping on without them lost a race
    on a loaded machine: the run ended before the restarted relay had them back.)"""
    r = Run(tmp_path, "relay", "--relays", "2", duration_s=30.0)
    runs.append(r)
    observe_ticks(r, 3.0)
    assert len(json.loads((r.folder / "run.json").read_text())["relays"]) == 2
    os.kill(r.pids()["router-relay-0"], signal.SIGKILL)
    r.finish()
    assert r.proc.returncode == 0, r.out + r.err
    assert "relay 0 died" in r.out and "restarting it" in r.out
    s = r.summary()
    assert s["router_restarts"] == 1 and s["ticks_run"] == s["ticks_recorded"] == 601, s
    last = {rid: max(json.loads(p)["seq"] for p in r.topics()[keys.cmd(r.run, rid)]) for rid in ("r1", "r2", "r3")}
    assert all(seq == 600 for seq in last.values()), last
    tc = s["tracker_counts"]
    assert tc["cmd_missing"] == 0 and tc["ticks_replayed"] >= 1, tc


def test_a_realtime_agent_acts_on_a_partial_tick_and_stops_when_its_pose_goes_stale(stack):
    """The agent blocks on its inbox until the next thing is due: a tick whose neighbours do not
    all report is still answered once its wait is over, and with no own pose for stale_s it
    publishes a stop, with nothing arriving to wake it."""
    svc, tr, cmds = lone_agent(stack)
    pose = tr.declare_publisher(keys.pose("it", "r1"))
    r2 = tr.declare_publisher(keys.position("it", "r2"))  # r5, r1's other neighbour, never reports
    r2.put(encode(Position(seq=0, t=0.0, x=1.0, y=0.5)))
    pose.put(encode(Pose(seq=0, t=0.0, x=0.0, y=0.0, theta=0.0)))
    assert cmds.wait(lambda it: len(it) >= 1, 10), stack.logs()
    first = json.loads(cmds.items[0][1])
    assert first["seq"] == 0 and first["v"] > 0  # answered without r5
    assert cmds.wait(lambda it: any(json.loads(p)["v"] == 0.0 for _k, p in it), 10), stack.logs()
    svc.close()
