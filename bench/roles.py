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
every sample beside the recorder (bench.loop.floor): what taking the run's samples into Python costs
there, with nothing done with them.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time
from pathlib import Path
from typing import NamedTuple

import numpy as np

from bench.common import _router, config, loop, start_run
from bench.run import table
from fleet.wire import keys

TICK_S = os.sysconf("SC_CLK_TCK")
ROOT = Path(__file__).resolve().parents[1]

def _start_floor(folder: Path):
    """The floor subscriber, once the run's folder names its router and holds its secrets."""
    cred = folder / "secrets" / "supervisor.cred.json"
    try:
        info = json.loads((folder / "run.json").read_text())
    except (OSError, ValueError):
        return None
    if not cred.exists():
        return None
    proc = loop("floor", info["endpoints"][0], keys.everything(info["run"]), cred)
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
    tracker steps its core and puts real views and truth (bench.loop.tracker_work), each agent
    decodes its view and runs the estimator and law (bench.loop.agent_work), a supervisor runs the
    observer's progress and viewer on the truth (bench.loop.observer_work), and a bare subscriber
    takes every sample into Python as the recorder does (bench.loop.floor). hz (with work): the
    loop on the wall clock at hz, with the share of robot-ticks missed and answers late."""
    router, ep = _router()
    procs = []
    try:
        if work:
            agents = [loop("agent_work", ep, n, i) for i in range(n)]
            watchers = {"supervisor": loop("observer_work", ep, n), "recorder": loop("floor", ep, "**")}
            tracker = ("tracker_work", ep, n, ticks, hz)
        else:
            agents = [loop("agent", ep, i, "callback") for i in range(n)]
            watchers = {}
            tracker = ("tracker", ep, n, ticks, "--cpu")
        procs = [*agents, *watchers.values()]
        for a in procs:
            a.stdout.readline()
        tr = loop(*tracker)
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
    (floor: with the bare subscriber beside the recorder, bench.loop.floor)."""
    with tempfile.TemporaryDirectory() as d:
        proc, folder = start_run(cfg, d)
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
    """The lockstep targets from the same runs as the roles table: fleet's figure, the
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
