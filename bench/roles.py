"""CPU a tick by role, fleet against the bare middleware, in one run (the targets table).

    python -m bench.roles [--sizes 5 20 50] [--ticks 1001] [--repeat 3] [--floor]     (python -m bench.perf --roles)

For each n: one lockstep `fleet run` (complete graph, noise on, point robots, transport auto)
with every process's CPU (user + system, /proc/<pid>/stat) sampled from "all alive" to the
summary; and the bare lockstep loop on zenoh-python (bench.perf: a tracker process that
publishes 3 messages a robot and waits for one answer per robot, n agent processes answering
in the callback, one router), its tracker's CPU from its own process clock over the loop, the
agents' and the router's from /proc over the same stretch; and the same loop with fleet's work
in each role and none of its nodes ("bare + work": the same work with none of fleet's nodes):
the bare tracker steps fleet's core and puts its real views and truth, each bare agent decodes
its view and runs the estimator and law (19) in its callback, a bare supervisor runs the
observer's progress and viewer on the truth, and a bare subscriber takes every sample into
Python as the recorder does (views at every n: fleet's transport auto takes keys at n = 5).
What a role costs there is what its work costs on this middleware and machine. Each figure
is CPU milliseconds per tick, the median of --repeat runs; the recorder's also per message
recorded, the supervisor's also split into the run (until the tracker is gone) and the
summary after it (closing the recording, analysing it); then the lockstep targets from the same
runs (TARGETS), bare + work beside each. --floor runs, in each fleet run, a bare subscriber of
every sample beside the recorder (FLOOR): what taking the run's samples into Python costs
there, with nothing done with them.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import NamedTuple

import numpy as np
import yaml

from bench.common import LOOP_AGENT, LOOP_POSE, LOOP_TRACKER_HEAD, _router, config
from bench.run import table
from fleet.wire import keys

TICK_S = os.sysconf("SC_CLK_TCK")
ROOT = Path(__file__).resolve().parents[1]

LOOP_TRACKER_CPU = LOOP_TRACKER_HEAD + """    print("start", flush=True)
    input()
    c0, w0 = time.process_time(), time.perf_counter()
    for k in range(ticks):
        tick()
    print(time.process_time() - c0, time.perf_counter() - w0, flush=True)
    input()
"""


# the bare agent doing the fleet agent's work in its callback: its view of n - 1 neighbours (the
# bare tracker's real payload, LOOP_TRACKER_WORK) decoded with its model, the estimator, the law
# (19), a Cmd encoded and put; no node around it (no lock, timers, tokens, counts or events)
LOOP_AGENT_WORK = """
import sys, threading, zenoh
sys.path.insert(0, {root!r})
from agents.estimator import VisualEstimator
from agents.policy import decide
from bench.common import config
from fleet.config_io import parse_experiment
from fleet.wire import keys
from fleet.wire.messages import Cmd, View, agent_config_for, decode, encode, view_bytes
cfg = agent_config_for(parse_experiment(config({n}, "complete", "lockstep", 20.0, True, 10, "view")), "loop", "{rid}")
est = VisualEstimator(cfg.neighbours, cfg.derivative_window_s, cfg.stale_s)
limit, lock, seq = view_bytes(len(cfg.neighbours)), threading.Lock(), [0]
conf = zenoh.Config(); conf.insert_json5("mode", '"client"'); conf.insert_json5("connect/endpoints", '["{ep}"]')
conf.insert_json5("scouting/multicast/enabled", "false")
def answer(smp):
    with lock:
        seq[0] += 1
        try:
            v = decode(View, smp.payload.to_bytes(), limit)
            for s in v.seen:
                track = est.tracks.get(s.id)
                if track is not None:
                    track.add_finite(v.t, s.x, s.y)
            est.add_own(v.t, v.x, v.y, v.theta)
            meas, _ = est.measure(v.t, 0.0, rates=False)
            d = decide(cfg, meas, 0.0)
            cmd = Cmd(t=v.t, seq=v.seq, v=d.v, omega=d.omega)
        except Exception as exc:  # said, and answered anyway: the loop must not wait for a timeout
            print(f"r{i}: {{type(exc).__name__}}: {{exc}}", file=sys.stderr, flush=True)
            cmd = Cmd(t=0.0, seq=seq[0], v=0.0, omega=0.0)
        pub.put(encode(cmd))
with zenoh.open(conf) as s:
    pub = s.declare_publisher("loop/r{i}/cmd")
    sub = s.declare_subscriber(keys.view("loop", "{rid}"), answer)
    print("ready", flush=True)
    sys.stdin.read()
"""


# the bare tracker doing the fleet tracker's work: its core stepped and each tick's views and
# truth encoded and put by the tracker's own code (TrackerNode.publish_tick, transport view), each
# command decoded with its model and applied in the callback; none of the node's clock around it
# (no liveliness, link or recorder checks, counts, events). hz 0: lockstep, the last answer of a
# tick wakes the loop; else real time, a tick every 1/hz s of wall time, and the answers to tick
# k not in when tick k + 1 starts are missed (those that come after it late), as fleet counts them
LOOP_TRACKER_WORK = """
import sys, threading, time, zenoh
sys.path.insert(0, {root!r})
from bench.common import config
from fleet.config_io import parse_experiment
from fleet.wire.messages import Cmd, decode
from tracker_sim.node import TrackerNode
n, ticks, hz = {n}, {ticks}, {hz}
exp = parse_experiment(config(n, "complete", "lockstep", 20.0, True, ticks + 10, "view"))
conf = zenoh.Config(); conf.insert_json5("mode", '"client"'); conf.insert_json5("connect/endpoints", '["{ep}"]')
conf.insert_json5("scouting/multicast/enabled", "false")
with zenoh.open(conf) as s:
    node = TrackerNode(s, exp, "loop", threading.Event(), log=lambda m: None)
    c = node.core
    lock, done, got = threading.Lock(), threading.Event(), [0]
    rid_of = {{f"loop/r{{i}}/cmd": f"r{{i + 1}}" for i in range(n)}}
    answered, missed, late = set(), [0], [0]
    def reply(smp):
        rid, cmd = rid_of[str(smp.key_expr)], decode(Cmd, smp.payload.to_bytes())
        with lock:
            if hz and cmd.seq != c.tick:
                late[0] += 1
                return
            c.set_command(rid, cmd.v, cmd.omega, c.t)
            answered.add(rid)
            got[0] += 1
            if got[0] >= n:
                done.set()
    sub = s.declare_subscriber("loop/*/cmd", reply)
    while not all(p.matching_status.matching for pubs in node.pubs.values() for p in pubs):
        time.sleep(0.01)
    def tick():
        with lock:
            got[0] = 0
            done.clear()
            node.publish_tick()
        done.wait(5)
        with lock:
            c.step()
    print("start", flush=True)
    input()
    c0, w0 = time.process_time(), time.perf_counter()
    if not hz:
        for k in range(ticks):
            tick()
    else:
        with lock:
            node.publish_tick()
        for k in range(1, ticks):
            time.sleep(max(0.0, w0 + k / hz - time.perf_counter()))  # the wall clock's schedule
            with lock:
                missed[0] += n - len(answered)
                answered.clear()
                c.step()
                node.publish_tick()
    print(time.process_time() - c0, time.perf_counter() - w0, missed[0], late[0], flush=True)
    input()
    node.close()
"""

# the bare supervisor doing the observer's work in its callback: every truth through the
# progress (the live criterion) and the viewer's frames, the fused poses from zenoh rings as
# the observer takes them; no queue, thread, events or console around it
LOOP_OBSERVER_WORK = """
import sys, threading, zenoh
sys.path.insert(0, {root!r})
from bench.common import config
from fleet.config_io import parse_experiment
from fleet.run.progress import Progress
from fleet.view.scan import scan_number
from fleet.view.viewer import Viewer, spec_for
from fleet.wire import keys
exp = parse_experiment(config({n}, "complete", "lockstep", 20.0, True, 10, "view"))
prog = Progress(exp, "loop")
prog.tolerances  # measured before the loop starts, as the supervisor does while processes start
viewer = Viewer(spec_for(exp, prog.sample_series), None, 0, sink=lambda i, b, ns: None)
conf = zenoh.Config(); conf.insert_json5("mode", '"client"'); conf.insert_json5("connect/endpoints", '["{ep}"]')
conf.insert_json5("scouting/multicast/enabled", "false")
with zenoh.open(conf) as s:
    rings = {{rid: (keys.view("loop", rid), s.declare_subscriber(keys.view("loop", rid), zenoh.handlers.RingChannel(8)))
             for rid in prog.ids}}
    latest = {{}}
    def estimates(t=None):
        for rid, (key, ring) in rings.items():
            while (smp := ring.try_recv()) is not None:
                latest[rid] = (key, "view", smp.payload.to_bytes())
        return dict(latest)
    prog.estimates = viewer.estimates = estimates
    lock = threading.Lock()
    def on_truth(smp):
        key, data = str(smp.key_expr), smp.payload.to_bytes()
        t = scan_number(data)
        with lock:
            prog.on_message(key, data, t)
            viewer.on_truth(prog.parsed(key).robot, data, round(t * 1e9))
    sub = s.declare_subscriber(keys.all_robots("loop", "truth"), on_truth)
    print("ready", flush=True)
    sys.stdin.read()
"""

# a bare subscriber: every sample under a key expression taken into Python as the recorder
# takes it (key, bytes, source stamp) and dropped. --floor runs it beside the recorder in the
# fleet run, with the supervisor's identity (its CPU a message is the floor under any Python
# recorder there); bare + work runs it as the loop's recorder. argv: endpoint, key expression,
# [credentials]; "ready" once subscribed, then each stdin line asks for the count so far.
FLOOR = """
import sys, threading, zenoh
from bench.roles import take_all
from fleet.wire import transport
from fleet.wire.acl import read_credentials
ep, key, cred = sys.argv[1], sys.argv[2], (sys.argv[3:] or [None])[0]
with zenoh.open(transport.client_config([ep], read_credentials(cred) if cred else None)) as s:
    sub = s.declare_subscriber(key, zenoh.handlers.FifoChannel(1 << 16))
    got = [0]
    threading.Thread(target=take_all, args=(sub, got), daemon=True).start()
    print("ready", flush=True)
    for _line in sys.stdin:
        print(got[0], flush=True)
"""


def take_all(sub, got: list) -> None:
    """Take each sample of sub into Python as the recorder does (key, bytes, source stamp), drop
    it and count it in got[0], until the subscriber goes (bench.recorder's bare subscriber too)."""
    import zenoh

    while True:
        try:
            smp = sub.recv()
        except zenoh.ZError:
            return
        ts = smp.timestamp
        str(smp.key_expr), smp.payload.to_bytes(), ts.get_time_as_ntp64().as_nanos() if ts else None
        got[0] += 1


def _start_floor(folder: Path):
    """The floor subscriber, once the run's folder names its router and holds its secrets."""
    cred = folder / "secrets" / "supervisor.cred.json"
    try:
        info = json.loads((folder / "run.json").read_text())
    except (OSError, ValueError):
        return None
    if not cred.exists():
        return None
    proc = subprocess.Popen([sys.executable, "-c", FLOOR, info["endpoints"][0], keys.everything(info["run"]),
                             str(cred)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, cwd=ROOT)
    proc.stdout.readline()  # subscribed
    return proc


def _floor_count(proc) -> int:
    proc.stdin.write("\n")
    proc.stdin.flush()
    return int(proc.stdout.readline())


def cpu_s(pid: int) -> float | None:
    try:
        f = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return (int(f[11]) + int(f[12])) / TICK_S  # utime, stime


def bare(n: int, ticks: int, work: bool = False, hz: float = 0.0) -> dict:
    """CPU ms a tick of the bare loop's tracker, each agent and the router, and its ticks/s;
    ``work``: every role does fleet's work for it with none of its node around it: the
    tracker steps its core and puts real views and truth (LOOP_TRACKER_WORK), each agent
    decodes its view and runs the estimator and law (LOOP_AGENT_WORK), a supervisor runs the
    observer's progress and viewer on the truth (LOOP_OBSERVER_WORK), and a bare subscriber
    takes every sample into Python as the recorder does (FLOOR). hz (with work): the
    loop on the wall clock at hz, with the share of robot-ticks missed and answers late."""
    router, ep = _router()
    procs = []
    try:
        spawn = (lambda code, *argv: subprocess.Popen([sys.executable, "-c", code, *argv], stdin=subprocess.PIPE,
                                                      stdout=subprocess.PIPE, text=True, cwd=ROOT))
        if work:
            agents = [spawn(LOOP_AGENT_WORK.format(ep=ep, i=i, rid=f"r{i + 1}", n=n, root=str(ROOT))) for i in range(n)]
            watchers = {"supervisor": spawn(LOOP_OBSERVER_WORK.format(ep=ep, n=n, root=str(ROOT))),
                        "recorder": spawn(FLOOR, ep, "**")}
            tracker = LOOP_TRACKER_WORK.format(ep=ep, n=n, ticks=ticks, root=str(ROOT), hz=hz)
        else:
            agents = [spawn(LOOP_AGENT.format(ep=ep, i=i, how="callback")) for i in range(n)]
            watchers = {}
            tracker = LOOP_TRACKER_CPU.format(ep=ep, n=n, ticks=ticks, payload=repr(LOOP_POSE))
        procs = [*agents, *watchers.values()]
        for a in procs:
            a.stdout.readline()
        tr = spawn(tracker)
        procs.append(tr)
        assert tr.stdout.readline().strip() == "start"
        others = [router, *agents, *watchers.values()]
        before = {p.pid: cpu_s(p.pid) or 0.0 for p in others}
        rec = watchers.get("recorder")
        msgs0 = _floor_count(rec) if rec else 0
        tr.stdin.write("\n")
        tr.stdin.flush()
        cpu, wall, *counted = map(float, tr.stdout.readline().split())
        after = {p.pid: cpu_s(p.pid) or 0.0 for p in others}
        msgs = (_floor_count(rec) - msgs0) if rec else 0
        tr.stdin.write("\n")
        tr.stdin.close()
        tr.wait(30)
        used = {p.pid: after[p.pid] - before[p.pid] for p in others}
        agent_s = sum(used[a.pid] for a in agents)
        out = {"each agent": 1e3 * agent_s / n / ticks, "tracker": 1e3 * cpu / ticks,
               "router": 1e3 * used[router.pid] / ticks}
        for role, w in watchers.items():
            out[role] = 1e3 * used[w.pid] / ticks
        if rec:
            out["supervisor, in the run"] = out["supervisor"]
            out["recorder us/message"] = 1e6 * used[rec.pid] / max(1, msgs)
        out["all processes"] = 1e3 * (cpu + sum(used.values())) / ticks
        out["ticks/s"] = ticks / wall
        if hz:
            out["missed %"], out["late %"] = (100 * k / (n * (ticks - 1)) for k in counted)
        return out
    finally:
        for a in procs:
            if a.stdin and not a.stdin.closed:
                a.stdin.close()
            a.wait(10)
        router.stdin.close()
        router.wait(10)


class Sampled(NamedTuple):
    used: dict[str, float]  # CPU seconds by process name, from "all alive" to the summary
    ticks: int  # ticks run
    wall: float  # wall seconds over the same stretch
    summary: dict  # summary.json
    supervisor_in_run: float  # the supervisor's CPU seconds of used until the tracker was gone
    floor_us: float | None = None  # --floor: the bare subscriber's CPU a message over the run


def sample(cfg: dict, floor: bool = False) -> Sampled:
    """Run one fleet run and sample every process's CPU from "all alive" to the summary
    (floor: with the bare subscriber beside the recorder, see FLOOR)."""
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "exp.yaml"
        path.write_text(yaml.safe_dump(cfg))
        folder = Path(d) / "run"
        proc = subprocess.Popen([sys.executable, "-m", "fleet", "run", str(path), "--out", str(folder)],
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=ROOT)
        last: dict[str, float] = {}
        base: dict[str, float] = {}
        pids: dict[str, int] = {}
        alive_at = end_at = None
        in_run = 0.0
        fl, fl_msgs, fl_cpu = None, [], []
        os.set_blocking(proc.stdout.fileno(), False)
        while proc.poll() is None:
            if floor and fl is None:
                fl = _start_floor(folder)
            for line in iter(proc.stdout.readline, ""):
                if "are alive" in line and alive_at is None:
                    alive_at = time.monotonic()
                    base = {k: cpu_s(p) or 0.0 for k, p in pids.items()}
                    base["supervisor"] = cpu_s(proc.pid) or 0.0
                    if fl is not None:
                        fl_msgs.append(_floor_count(fl))
                        fl_cpu.append(cpu_s(fl.pid) or 0.0)
                if line.startswith("recorded ") and end_at is None:
                    end_at = time.monotonic()
            if not pids and (folder / "pids.json").exists():
                try:
                    pids = json.loads((folder / "pids.json").read_text())
                except ValueError:
                    pids = {}
            tracker_alive = False
            for k, p in list(pids.items()) + [("supervisor", proc.pid)]:
                c = cpu_s(p)
                if c is not None:
                    last[k] = c
                    tracker_alive |= k == "tracker"
            if alive_at is not None and tracker_alive:
                in_run = last.get("supervisor", 0.0)  # until the tracker is gone
            elif fl is not None and len(fl_msgs) == 1 and alive_at is not None:
                fl_msgs.append(_floor_count(fl))  # the tracker is gone: the run's samples are in
                fl_cpu.append(cpu_s(fl.pid) or 0.0)
            time.sleep(0.02)  # a sampling period, not a synchronisation
        summary = json.loads((folder / "summary.json").read_text())
        if fl is not None:
            fl.stdin.close()
            fl.wait(10)
    used = {k: c - base.get(k, 0.0) for k, c in last.items()}
    wall = (end_at - alive_at) if alive_at and end_at else float("nan")
    floor_us = (1e6 * (fl_cpu[1] - fl_cpu[0]) / max(1, fl_msgs[1] - fl_msgs[0])) if len(fl_msgs) == 2 else None
    return Sampled(used, summary["tracker_counts"]["ticks"], wall, summary, in_run - base.get("supervisor", 0.0),
                   floor_us)


def fleet(n: int, ticks: int, floor: bool = False) -> dict:
    """CPU ms a tick by role of one lockstep fleet run, sampled from all-alive to the summary."""
    got = sample(config(n, "complete", "lockstep", 20.0, True, ticks=ticks, transport="auto"), floor)
    ran, summary = got.ticks, got.summary
    roles: dict[str, float] = {}
    for k, c in got.used.items():
        role = "each agent" if k.startswith("agent-") else ("router" if k.startswith("router") else k)
        roles[role] = roles.get(role, 0.0) + c
    out = {role: 1e3 * c / ran for role, c in roles.items()}
    out["each agent"] /= n
    out["all processes"] = 1e3 * sum(roles.values()) / ran
    # the rest of the supervisor's: closing the recording, analysing it, the summary
    out["supervisor, in the run"] = 1e3 * got.supervisor_in_run / ran
    out["supervisor, summary"] = out["supervisor"] - out["supervisor, in the run"]
    out["recorder us/message"] = 1e6 * roles.get("recorder", 0.0) / max(1, summary.get("messages", 1))
    out["ticks/s"] = ran / got.wall
    if got.floor_us is not None:
        out["bare subscriber us/message"] = got.floor_us
    return out


ROLES = ("each agent", "tracker", "supervisor", "supervisor, in the run", "supervisor, summary", "recorder",
         "recorder us/message", "bare subscriber us/message", "router", "all processes", "ticks/s")


# the lockstep targets: (case, n, figure, target, at least)
TARGETS = (("agent CPU a tick, n = 50 [ms]", 50, "each agent", 0.40, False),
           ("tracker CPU a tick, n = 5 [ms]", 5, "tracker", 1.0, False),
           ("tracker CPU a tick, n = 50 [ms]", 50, "tracker", 4.0, False),
           ("recorder CPU a message, n = 50 [us]", 50, "recorder us/message", 15.0, False),
           ("supervisor CPU a tick, n = 50 [ms]", 50, "supervisor", 2.0, False),
           ("supervisor CPU a tick in the run, n = 50 [ms]", 50, "supervisor, in the run", 2.0, False),
           ("lockstep n = 5 [ticks/s]", 5, "ticks/s", 300.0, True),
           ("lockstep n = 50 [ticks/s]", 50, "ticks/s", 45.0, True))


def targets_table(got: dict) -> list[tuple]:
    """Issue 32's lockstep targets from the same runs as the roles table: fleet's figure, the
    target, whether it is met, and the bare loop doing the same work (bare + work) beside it:
    a target fleet misses and bare + work misses too is the work's cost here, not the node's."""
    rows = []
    for case, n, key, target, at_least in TARGETS:
        if n not in got:
            continue
        f, w = got[n][0].get(key), got[n][2].get(key)
        if f is None:
            continue
        met = f >= target if at_least else f <= target
        rows.append((case, f"{f:.2f}", f"{'>=' if at_least else '<='} {target:g}", "yes" if met else "NO",
                     "-" if w is None else f"{w:.2f}"))
    table("the lockstep targets (the same runs)", ["case", "fleet", "target", "met", "bare + work"], rows)
    return rows


def _median(runs: list[dict]) -> dict:
    """Each figure's median over repeated runs (a run on two shared cores varies by 20-30 %)."""
    return {k: float(np.median([r[k] for r in runs if k in r])) for k in runs[0]}


def roles_table(sizes=(5, 20, 50), ticks: int = 1001, repeat: int = 3, floor: bool = False) -> dict:
    got = {}
    for n in sizes:
        bare_ticks = max(ticks, 2000 if n <= 5 else 1000)
        runs = [(fleet(n, ticks, floor), bare(n, bare_ticks), bare(n, bare_ticks, work=True)) for _ in range(repeat)]
        got[n] = tuple(_median([r[k] for r in runs]) for k in range(3))
        print(f"  n = {n}: fleet {got[n][0]}, bare {got[n][1]}, bare + work {got[n][2]}", flush=True)
    head = ["role"] + [f"{w} n = {n}" for n in sizes for w in ("fleet", "bare", "bare + work")]
    rows = []
    for role in ROLES:
        row = [role]
        for n in sizes:
            for src in got[n]:
                v = src.get(role)
                row.append("-" if v is None else (f"{v:.0f}" if role == "ticks/s" else f"{v:.2f}"))
        rows.append(row)
    table(f"CPU ms a tick by role (lockstep, complete, noise on, transport auto; median of {repeat} runs of "
          f"{ticks} ticks; {os.cpu_count()} cores, {platform.machine()}). bare: the loop on zenoh alone; bare + "
          f"work: each of its roles does fleet's work (the tracker's core and payloads, the agents' view, "
          f"estimator and law, the observer's progress and viewer; the recorder's column a bare subscriber "
          f"of every sample) with none of fleet's nodes", head, rows)
    targets_table(got)
    return got


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(prog="python -m bench.roles", description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", nargs="*", type=int, default=[5, 20, 50])
    ap.add_argument("--ticks", type=int, default=1001)
    ap.add_argument("--repeat", type=int, default=3, help="runs of each case; the table shows medians")
    ap.add_argument("--floor", action="store_true",
                    help="run a bare subscriber of every sample beside the recorder in each fleet run "
                         "(the floor under the recorder's CPU a message; it adds one subscriber's load)")
    args = ap.parse_args(argv)
    roles_table(tuple(args.sizes), args.ticks, args.repeat, args.floor)


if __name__ == "__main__":
    main()
