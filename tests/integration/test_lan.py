"""The LAN deployment on emulated hosts (network namespaces): the supervisor and router on one
host, the tracker on another, each robot on its own; mutual TLS across them; packet loss and
partitions from nftables in a host's namespace (tests/integration/netns.py)."""

from __future__ import annotations

import json
import queue
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import yaml

from fleet.analysis.reading import iter_messages
from fleet.wire import keys
from tests.integration import netns
from tests.integration.conftest import ROOT
from tests.waiting import poll

WHY = netns.unavailable()
# each test first removes the namespaces of test processes that are gone (netns.remove_stale),
# never another worker's live ones
pytestmark = [pytest.mark.lan,
              pytest.mark.skipif(WHY is not None, reason=f"emulated LAN hosts: {WHY}")]
PAPER = ROOT / "configs" / "paper"
PORT = 7447


@pytest.fixture
def make_lan():
    netns.remove_stale()
    made: list[netns.Lan] = []

    def make(robots: int) -> netns.Lan:
        lan = netns.Lan(["sup", "trk", *(f"r{k + 1}" for k in range(robots))])
        made.append(lan)
        return lan

    yield make
    for lan in made:
        lan.close()


def fig8(tmp_path: Path, **over) -> Path:
    data = yaml.safe_load((PAPER / "fig08_circle_complete.yaml").read_text())
    for k, v in over.items():
        data[k] = {**data[k], **v} if isinstance(v, dict) and isinstance(data.get(k), dict) else v
    tmp_path.mkdir(parents=True, exist_ok=True)
    path = tmp_path / "fig8.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


class LanRun:
    """fleet run --deploy lan on host 'sup'; each printed command run on its own host."""

    def __init__(self, lan: netns.Lan, tmp_path: Path, cfg: Path, *extra: str, scheme: str = "tls"):
        self.lan = lan
        self.folder = tmp_path / "run"
        ep = f"{scheme}/{lan.addr('sup')}:{PORT}"
        self.sup = subprocess.Popen(lan.argv("sup", [sys.executable, "-m", "fleet", "run", str(cfg), "--deploy", "lan",
                                                      "--listen", ep, "--advertise", ep, "--out", str(self.folder),
                                                      *extra]),
                                    cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        self.hosts: dict[str, subprocess.Popen] = {}
        self.lines: list[str] = []
        n = yaml.safe_load(cfg.read_text())["robots"]["count"]
        cmds = []
        for line in self.sup.stdout:
            self.lines.append(line)
            if line.strip().startswith("fleet "):
                cmds.append(line.split())
                if len(cmds) == n + 1:
                    break
        assert len(cmds) == n + 1, "".join(self.lines)
        self.logs: dict[str, Path] = {}
        for c in cmds:
            host = "trk" if c[1] == "tracker" else c[c.index("--id") + 1]
            assert "--connect" in c and c[c.index("--connect") + 1] == ep
            self.logs[host] = tmp_path / f"host-{host}.log"
            with open(self.logs[host], "w") as log:  # what a host's process said, for a failure's message
                self.hosts[host] = subprocess.Popen(lan.argv(host, [sys.executable, "-m", "fleet", *c[1:]]), cwd=ROOT,
                                                    stdout=log, stderr=subprocess.STDOUT)
        self.run = json.loads((self.folder / "run.json").read_text())["run"]
        # the supervisor's lines through a queue, so a wait for one has a deadline even when
        # the supervisor falls silent
        self.queue: queue.Queue = queue.Queue()
        self.reader = threading.Thread(target=self._read, daemon=True)
        self.reader.start()

    def _read(self) -> None:
        for line in self.sup.stdout:
            self.queue.put(line)
        self.queue.put(None)

    def wait_line(self, needle: str, timeout_s: float = 120) -> str:
        end = time.monotonic() + timeout_s
        while (left := end - time.monotonic()) > 0:
            try:
                line = self.queue.get(timeout=left)
            except queue.Empty:
                break
            if line is None:
                self.queue.put(None)  # the end stays the end for the next wait
                break
            self.lines.append(line)
            if needle in line:
                return line
        return ""

    def finish(self, timeout_s: float = 600) -> int:
        try:
            self.sup.wait(timeout=timeout_s)
            self.reader.join(timeout=10)
            while True:
                line = self.queue.get_nowait() if not self.queue.empty() else None
                if line is None:
                    break
                self.lines.append(line)
            for host, p in self.hosts.items():  # they leave by themselves once the tracker is gone
                try:
                    p.wait(timeout=60)
                except subprocess.TimeoutExpired:
                    pytest.fail(f"{host} did not leave after the run; its stacks:\n{self._stacks(host)}\n{self.out}")
        finally:
            for p in [self.sup, *self.hosts.values()]:
                if p.poll() is None:
                    p.kill()
                    p.wait()
        return self.sup.returncode

    def _stacks(self, host: str) -> str:
        """What a host's process that did not leave is waiting on (faulthandler on SIGUSR1)."""
        log = self.logs[host]
        before = log.stat().st_size
        self.hosts[host].send_signal(signal.SIGUSR1)
        poll(lambda: "most recent call first" in log.read_text(errors="replace")[before:], 10)
        return log.read_text(errors="replace")[before:]

    @property
    def out(self) -> str:
        tails = [f"--- {h}: " + " | ".join(p.read_text(errors="replace").splitlines()[-5:])
                 for h, p in self.logs.items() if p.is_file() and p.stat().st_size]
        return "".join(self.lines) + "\n".join(tails)

    def summary(self) -> dict:
        return json.loads((self.folder / "summary.json").read_text())

    def truth(self) -> dict[str, list[dict]]:
        by: dict[str, list[dict]] = {}
        for topic, _t, data in iter_messages(self.folder / "run.mcap"):
            if topic.endswith("/truth"):
                by.setdefault(topic.split("/")[-2], []).append(json.loads(data))
        return by


def in_host(lan: netns.Lan, host: str, code: str, timeout=60) -> subprocess.CompletedProcess:
    return subprocess.run(lan.argv(host, [sys.executable, "-c", code]), capture_output=True, text=True, cwd=ROOT,
                          timeout=timeout)


@pytest.mark.parametrize("scheme", ["tls", "quic"])
@pytest.mark.slow
def test_across_hosts_mutual_tls_and_the_acl_hold(make_lan, tmp_path, scheme):
    lan = make_lan(4)
    # the per-key contract (transport keys): the safety filter's views are off here, and so
    # contacts are allowed (this test is about who may read what)
    cfg = fig8(tmp_path, name="lan-acl", duration_s=20.0, robots={"count": 4}, topology="ring",
               criterion={"kind": "none", "allow_contact": True}, safety={"enabled": False})
    r = LanRun(lan, tmp_path, cfg, scheme=scheme)
    assert "are alive" in r.wait_line("are alive"), r.out
    bundle = r.folder / "secrets" / "robot-r1"
    ep = f"{scheme}/{lan.addr('sup')}:{PORT}"
    # from robot r1's host, with r1's certificate: its neighbours' positions, never r3's
    spy = in_host(lan, "r1", f"""
import json, zenoh
from fleet.wire import certs, keys, transport
from tests.integration.conftest import Collector
with zenoh.open(transport.client_config([{ep!r}], certs.Bundle({str(bundle)!r}))) as s:
    near, far = Collector(), Collector()
    s.declare_subscriber(keys.position({r.run!r}, "r2"), near)
    s.declare_subscriber(keys.position({r.run!r}, "r3"), far)
    ok = near.wait(lambda it: len(it) >= 20, 30)
    print(json.dumps({{"near": len(near.items), "far": len(far.items), "ok": ok}}))
""")
    assert spy.returncode == 0, spy.stderr
    seen = json.loads(spy.stdout.strip().splitlines()[-1])
    assert seen["ok"] and seen["far"] == 0, seen
    # the router speaks TLS only: a plain TCP client with r1's name gets nowhere
    plain = in_host(lan, "r1", f"""
import zenoh
from fleet.wire import transport
try:
    zenoh.open(transport.client_config(["tcp/{lan.addr('sup')}:{PORT}"], None, timeout_ms=2000)).close()
    print("connected")
except zenoh.ZError:
    print("refused")
""")
    assert plain.stdout.strip() == "refused", plain.stdout + plain.stderr
    assert r.finish() == 0, r.out
    s = r.summary()
    assert s["ticks_run"] == s["ticks_recorded"] == 401
    assert json.loads((r.folder / "run.json").read_text())["tls"] is True
    assert not (r.folder / "secrets").exists()


def _lockstep_truth(make_lan, tmp_path, loss: float) -> list[tuple[str, bytes]]:
    lan = make_lan(5)
    for k in range(5):
        lan.loss(f"r{k + 1}", loss)
    cfg = fig8(tmp_path, name="lan-lock", duration_s=4.0, clock={"mode": "lockstep", "tick_timeout_s": 60.0})
    r = LanRun(lan, tmp_path, cfg)
    assert r.finish() == 1, r.out  # 4 s is not enough to form: the run completes and fails its criterion
    s = r.summary()
    assert s["ticks_run"] == s["ticks_recorded"] == 81 and s["tracker_counts"]["cmd_missing"] == 0, s
    lan.close()
    return sorted((t, d) for t, _lt, d in iter_messages(r.folder / "run.mcap") if t.endswith("/truth"))


@pytest.mark.slow
@pytest.mark.lasts(50)
def test_lockstep_with_10_percent_loss_is_byte_identical_to_the_loss_free_run(make_lan, tmp_path):
    clean = _lockstep_truth(make_lan, tmp_path / "a", 0.0)
    lossy = _lockstep_truth(make_lan, tmp_path / "b", 0.10)
    strip = [(t.split("/", 2)[2], d) for t, d in clean]  # run ids differ, the rest may not
    assert [(t.split("/", 2)[2], d) for t, d in lossy] == strip and len(strip) == 5 * 81


@pytest.mark.slow
@pytest.mark.lasts(80)
def test_realtime_with_10_percent_loss_on_every_robot_host_forms_but_is_not_real_time(make_lan, tmp_path):
    lan = make_lan(5)
    for k in range(5):
        lan.loss(f"r{k + 1}", 0.10)
    # over QUIC (mutual TLS 1.3 on UDP): TLS over TCP stalls on every loss for the 200 ms minimum
    # retransmission timeout and misses the strict criterion here (docs/benchmarks.md)
    # up to 240 s rather than the figure's 150: a quarter of the commands missing slows the law
    # down, and the strict criterion settled at 102 s here and after 150 s on a slower machine;
    # the run stops once it has held
    cfg = fig8(tmp_path, name="lan-loss", duration_s=240.0, clock={"mode": "realtime", "time_scale": 2.0},
               criterion={"stop_on_pass": True})
    r = LanRun(lan, tmp_path, cfg, scheme="quic")
    code = r.finish()
    s = r.summary()
    # the formation forms; but at x2 (25 ms ticks) a lost packet's retransmission makes a
    # quarter of the commands miss their tick, and the verdict says the run was not real time
    assert s["formation_passed"], r.out
    # (a tracker that fell behind the wall clock, on a loaded host, is the same verdict's other line)
    assert code == 1 and all(f.startswith("not real time: ") for f in s["failures"]), r.out
    assert any("steered by a stale command" in f for f in s["failures"]), r.out
    tc = s["tracker_counts"]
    # the link's effect is in the summary: commands that missed their tick or came late
    assert s["missed_frac"] > 0.02 and tc["cmd_missing"] + tc["cmd_late"] > 0, tc
    assert "missing cmds" in r.out and "stale_neighbour" in json.dumps(s["agent_counts"])
    # stopped by the pass (before the 240 s), every tick it ran in the recording
    assert s["ticks_run"] == s["ticks_recorded"] < 4801 and s["settling_time"] is not None, s


@pytest.mark.slow
@pytest.mark.lasts(60)
def test_a_partitioned_robot_host_stops_by_the_watchdog_and_rejoins(make_lan, tmp_path):
    lan = make_lan(5)
    # the bare law (no safety filter, robots pass through each other): a robot that is not cut
    # off never slows down, so any stop is the watchdog's
    # a 5 s outage of 1 robot in 5 over 40 s is 2.5 % of the robot-ticks: the bound is raised
    # for this test of the watchdog (a run with it at its default fails, as it should)
    cfg = fig8(tmp_path, name="lan-part", duration_s=40.0,
               clock={"mode": "realtime", "time_scale": 1.0, "max_missed_frac": 0.1},
               criterion={"kind": "none", "allow_contact": True}, safety={"enabled": False},
               robots={"on_contact": "pass"})
    r = LanRun(lan, tmp_path, cfg)
    assert "are alive" in r.wait_line("are alive"), r.out
    assert r.wait_line("t=")  # ticks flowing
    ready = threading.Event()
    ready.wait(8.0)  # let the run go 8 s of wall (= sim) time before the fault: the schedule of the experiment
    lan.partition("r3")
    ready.wait(5.0)  # a 5 s partition (the fault's length, not a synchronisation)
    lan.heal("r3")
    assert r.finish() == 0, r.out
    s = r.summary()
    gaps = s["link_gaps_s"]
    assert set(gaps) == {"r3"} and 4.0 < gaps["r3"] < 9.0, gaps  # reported, and only for r3
    assert "link gap   r3" in r.out
    truth = r.truth()
    stopped = [m["t"] for m in truth["r3"] if m["v"] == 0.0 and m["t"] > 1.0]
    assert stopped and max(stopped) - min(stopped) > 3.0  # r3 stood still through the partition
    assert all(m["v"] > 0 for rid in ("r1", "r2", "r4", "r5") for m in truth[rid] if m["t"] > 1.0)
    assert truth["r3"][-1]["v"] > 0  # and drove again once it rejoined
    # it stopped within the watchdog (0.5 s) of the last command that reached the tracker
    cmds = [json.loads(d)["t"] for tp, _lt, d in iter_messages(r.folder / "run.mcap")
            if tp == keys.cmd(r.run, "r3")]
    last = max(c for c in cmds if c < min(stopped))
    # watchdog, a tick for the stop to show in the truth, and a tick more: a command is aged
    # from its receipt (tracker_sim.clocks._apply), and an answer that came a tick late (a loaded
    # machine; counted late) was received at the tick after its own t (CI: 8.35 -> 9.0)
    assert min(stopped) - last <= 0.5 + 0.1 + 0.05 + 1e-9, (last, min(stopped))
    assert s["tracker_counts"]["watchdog_stops"] >= 1
    # the fault harness's invariants (bench.faults) hold through the cut link: every tick recorded,
    # no robot moved without a young valid command of its own, nothing of the run left behind
    from bench.faults import check
    from fleet.config_io import load_experiment

    held = check({"folder": r.folder, "done": [], "code": 0}, load_experiment(cfg))
    assert all(ok for ok, _ in held.values()), held


@pytest.mark.slow
@pytest.mark.lasts(50)
def test_a_partitioned_tracker_host_fails_the_run_saying_what_was_lost(make_lan, tmp_path):
    lan = make_lan(3)
    cfg = fig8(tmp_path, name="lan-trk", duration_s=25.0, robots={"count": 3},
               clock={"mode": "realtime", "time_scale": 1.0}, criterion={"kind": "none"})
    r = LanRun(lan, tmp_path, cfg)
    assert "are alive" in r.wait_line("are alive"), r.out
    assert r.wait_line("t=")
    pause = threading.Event()
    pause.wait(6.0)  # the fault's schedule
    lan.partition("trk")
    pause.wait(6.0)  # longer than the 3 s lease: the tracker's session is dropped
    lan.heal("trk")
    assert r.finish() == 1, r.out
    s = r.summary()
    assert any(f.startswith("the recording misses") for f in s["failures"]), s["failures"]
    assert "FAILED     the recording misses" in r.out
    assert s["tracker_counts"]["watchdog_stops"] >= 3  # every robot stopped while cut off
