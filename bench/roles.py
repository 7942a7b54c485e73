"""CPU a tick by role, fleet against the bare middleware, in one run (issue 32's table).

    python -m bench.roles [--sizes 5 20 50] [--ticks 1001] [--repeat 3] [--floor]     (python -m bench.perf --roles)

For each n: one lockstep `fleet run` (complete graph, noise on, point robots, transport auto)
with every process's CPU (user + system, /proc/<pid>/stat) sampled from "all alive" to the
summary; and the bare lockstep loop on zenoh-python (bench.perf: a tracker process that
publishes 3 messages a robot and waits for one answer per robot, n agent processes answering
in the callback, one router), its tracker's CPU from its own process clock over the loop, the
agents' and the router's from /proc over the same stretch; and the same loop with the fleet
agent's work in each bare agent's callback (a real view decoded with its model, the estimator,
law (19), a Cmd encoded: LOOP_AGENT_WORK), which is what the agent's role costs without its
node. Each figure is CPU milliseconds per tick, the median of --repeat runs; the recorder's
also per message recorded, the supervisor's also split into the run (until the tracker is
gone) and the summary after it (closing the recording, analysing it). --floor runs, in each
fleet run, a bare subscriber of every sample beside the recorder (FLOOR): what taking the
run's samples into Python costs there, with nothing done with them.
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

from bench.perf import LOOP_AGENT, LOOP_POSE, LOOP_TRACKER_HEAD, _router, config
from bench.run import table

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


# the bare agent doing the fleet agent's work in its callback: a view of n - 1 neighbours (the
# tracker's real payload) decoded with its model, the estimator, the law (19), a Cmd encoded and
# put; no node around it (no lock, timers, tokens, counts or events)
LOOP_AGENT_WORK = """
import sys, threading, zenoh
sys.path.insert(0, {root!r})
from agents.estimator import VisualEstimator
from agents.policy import decide
from bench.perf import config
from fleet.config_io import parse_experiment
from fleet.wire.messages import Cmd, View, agent_config_for, decode, encode, view_bytes
cfg = agent_config_for(parse_experiment(config({n}, "complete", "lockstep", 20.0, True, 10, "view")), "loop", "{rid}")
est = VisualEstimator(cfg.neighbours, cfg.derivative_window_s, cfg.stale_s)
limit, lock, seq = view_bytes(len(cfg.neighbours)), threading.Lock(), [0]
conf = zenoh.Config(); conf.insert_json5("mode", '"client"'); conf.insert_json5("connect/endpoints", '["{ep}"]')
conf.insert_json5("scouting/multicast/enabled", "false")
def answer(smp):
    with lock:
        seq[0] += 1
        v = decode(View, smp.payload.to_bytes(), limit)
        t = 0.05 * seq[0]  # the loop repeats one view: a fresh stamp a tick for the estimator
        for s in v.seen:  # one view for all: robot r{i}'s own entry is not its neighbour's
            track = est.tracks.get(s.id)
            if track is not None:
                track.add_finite(t, s.x, s.y)
        est.add_own(t, v.x, v.y, v.theta)
        meas, _ = est.measure(t, 0.0, rates=False)
        d = decide(cfg, meas, 0.0)
        pub.put(encode(Cmd(t=t, seq=seq[0], v=d.v, omega=d.omega)))
with zenoh.open(conf) as s:
    pub = s.declare_publisher("loop/r{i}/cmd")
    sub = s.declare_subscriber("loop/r{i}/pose", answer)
    print("ready", flush=True)
    sys.stdin.read()
"""


def _view_payload(n: int) -> bytes:
    """A View of robot r1 listing n - 1 neighbours, as the tracker encodes it."""
    from fleet.wire.messages import Seen, View, encode

    return encode(View(seq=1, t=0.05, x=0.0, y=0.0, theta=0.3, cov=[0.0] * 9,
                       seen=[Seen(id=f"r{j + 1}", x=0.3 * j, y=1.0 + 0.01 * j) for j in range(1, n)]))


# --floor: a bare subscriber beside the recorder in the same fleet run, with the supervisor's
# identity: every sample of the run taken into Python as the recorder takes it (key, bytes,
# source stamp) and dropped. Its CPU a message is the floor under any Python recorder there.
# stdin: each line asks for the count so far (printed); end of file ends it.
FLOOR = """
import sys, threading, zenoh
from bench.roles import take_all
from fleet.wire import keys, transport
from fleet.wire.acl import read_credentials
ep, run, cred = sys.argv[1:4]
with zenoh.open(transport.client_config([ep], read_credentials(cred))) as s:
    sub = s.declare_subscriber(keys.everything(run), zenoh.handlers.FifoChannel(1 << 16))
    got = [0]
    threading.Thread(target=take_all, args=(sub, got), daemon=True).start()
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
    return subprocess.Popen([sys.executable, "-c", FLOOR, info["endpoints"][0], info["run"], str(cred)],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, cwd=ROOT)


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


def bare(n: int, ticks: int, work: bool = False) -> dict:
    """CPU ms a tick of the bare loop's tracker, each agent and the router, and its ticks/s;
    ``work``: the tracker's pose is a real view of n - 1 neighbours and each agent does the
    fleet agent's work on it in its callback (LOOP_AGENT_WORK)."""
    router, ep = _router()
    agents = []
    try:
        agent = (lambda i: LOOP_AGENT_WORK.format(ep=ep, i=i, rid=f"r{i + 1}", n=n, root=str(ROOT))) if work else (
            lambda i: LOOP_AGENT.format(ep=ep, i=i, how="callback"))
        agents = [subprocess.Popen([sys.executable, "-c", agent(i)], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                   text=True) for i in range(n)]
        for a in agents:
            a.stdout.readline()
        payload = _view_payload(n) if work else LOOP_POSE
        tracker = LOOP_TRACKER_CPU.format(ep=ep, n=n, ticks=ticks, payload=repr(payload))
        tr = subprocess.Popen([sys.executable, "-c", tracker],
                              stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        assert tr.stdout.readline().strip() == "start"
        before = {p.pid: cpu_s(p.pid) or 0.0 for p in [router, *agents]}
        tr.stdin.write("\n")
        tr.stdin.flush()
        cpu, wall = map(float, tr.stdout.readline().split())
        after = {p.pid: cpu_s(p.pid) or 0.0 for p in [router, *agents]}
        tr.stdin.write("\n")
        tr.stdin.close()
        tr.wait(30)
        agent_s = sum(after[a.pid] - before[a.pid] for a in agents)
        return {"each agent": 1e3 * agent_s / n / ticks, "tracker": 1e3 * cpu / ticks,
                "router": 1e3 * (after[router.pid] - before[router.pid]) / ticks,
                "all processes": 1e3 * (cpu + agent_s + after[router.pid] - before[router.pid]) / ticks,
                "ticks/s": ticks / wall}
    finally:
        for a in agents:
            if a.stdin:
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


def _median(runs: list[dict]) -> dict:
    """Each figure's median over repeated runs (a run on two shared cores varies by 20-30 %)."""
    return {k: float(np.median([r[k] for r in runs if k in r])) for k in runs[0]}


def roles_table(sizes=(5, 20, 50), ticks: int = 1001, repeat: int = 3, floor: bool = False) -> dict:
    got = {}
    for n in sizes:
        bare_ticks = max(ticks, 2000 if n <= 5 else 1000)
        runs = [(fleet(n, ticks, floor), bare(n, bare_ticks), bare(n, bare_ticks, work=True)) for _ in range(repeat)]
        got[n] = tuple(_median([r[k] for r in runs]) for k in range(3))
        print(f"  n = {n}: fleet {got[n][0]}, bare {got[n][1]}, bare + the agent's work {got[n][2]}", flush=True)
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
          f"work: its agents decode a real view and run the estimator and law (19) in the callback", head, rows)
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
