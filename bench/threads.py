"""Where a run's time goes, thread by thread: python -m bench.threads [N ...] [--ticks K].

Runs one lockstep `fleet run` per N (complete graph, noise on, transport auto) and reads every
thread of every process from /proc/<pid>/task/<tid>/: schedstat (ns on a CPU, ns waiting on a
run queue, timeslices run: each a wake-up) and status (voluntary and involuntary context
switches), from "all alive" to the last reading before the tracker exits. Threads are grouped
by process role and thread name (zenoh names its runtime threads app-0, net-0, rx-0, tx-0,
acc-0; Python's own are "python"); the agents' rows are the mean over the agents. It prints,
a tick: CPU ms, ms waiting for a core, wake-ups, and context switches.

What it says: how many threads a tick wakes in each process, and how long a woken thread waits
for a core before it runs (the cost of 50 processes on 2 cores, beside what they compute).
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from collections import defaultdict


from bench.common import config, start_run
from bench.run import table

FIELDS = ("cpu_ns", "wait_ns", "slices", "vol", "invol")


def threads_of(pid: int) -> dict[int, tuple[str, tuple[int, ...]]]:
    """Every thread of pid: tid -> (name, (cpu_ns, wait_ns, slices, voluntary, involuntary))."""
    out = {}
    try:
        tids = os.listdir(f"/proc/{pid}/task")
    except OSError:
        return out
    for tid in tids:
        base = f"/proc/{pid}/task/{tid}"
        try:
            with open(f"{base}/comm") as f:
                name = f.read().strip()
            with open(f"{base}/schedstat") as f:
                cpu, wait, slices = (int(x) for x in f.read().split())
            vol = invol = 0
            with open(f"{base}/status") as f:
                for line in f:
                    if line.startswith("voluntary_ctxt_switches"):
                        vol = int(line.split()[1])
                    elif line.startswith("nonvoluntary_ctxt_switches"):
                        invol = int(line.split()[1])
        except (OSError, ValueError):
            continue
        if int(tid) == pid:
            name = "main"
        elif name.startswith(("agent-", "tracker", "recorder", "supervisor", "router")) or name == "python":
            name = "python thread"  # zenoh-python's callback thread and ours take the process's name
        out[int(tid)] = (name, (cpu, wait, slices, vol, invol))
    return out


def role_of(key: str) -> str:
    return "agent" if key.startswith("agent-") else "router" if key.startswith("router") else key


def run(n: int, ticks: int) -> tuple[dict, int, int]:
    """One run: {(role, thread name): summed deltas}, its ticks, and the agents counted."""
    cfg = config(n, "complete", "lockstep", 20.0, True, ticks=ticks, transport="auto")
    with tempfile.TemporaryDirectory() as d:
        proc, folder = start_run(cfg, d)
        os.set_blocking(proc.stdout.fileno(), False)
        pids: dict[str, int] = {}
        base: dict[tuple[str, int], tuple[str, tuple[int, ...]]] = {}
        last: dict[tuple[str, int], tuple[str, tuple[int, ...]]] = {}
        alive = False
        t0 = t1 = 0.0
        while proc.poll() is None:
            for line in iter(proc.stdout.readline, ""):
                alive |= "are alive" in line
            if not pids and (folder / "pids.json").exists():
                try:
                    pids = {**json.loads((folder / "pids.json").read_text()), "supervisor": proc.pid}
                except ValueError:
                    pids = {}
            if alive and pids:
                now = {(k, tid): v for k, p in pids.items() for tid, v in threads_of(p).items()}
                if not base:
                    base, t0 = now, time.monotonic()
                if any(k == "tracker" for k, _ in now):  # the run goes on: keep the newest reading
                    last.update(now)
                    t1 = time.monotonic()
            time.sleep(0.02)  # a sampling period, not a synchronisation
        ran = json.loads((folder / "summary.json").read_text())["tracker_counts"]["ticks"]
    sums: dict[tuple[str, str], list[int]] = defaultdict(lambda: [0] * len(FIELDS))
    for key, (name, vals) in last.items():
        b = base.get(key, (name, (0,) * len(FIELDS)))[1]
        row = sums[(role_of(key[0]), name)]
        for i, (a, z) in enumerate(zip(b, vals)):
            row[i] += z - a
    return sums, ran, sum(1 for k in pids if k.startswith("agent-")), t1 - t0


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sizes", nargs="*", type=int, default=[5, 50])
    ap.add_argument("--ticks", type=int, default=401)
    args = ap.parse_args(argv)
    for n in args.sizes:
        sums, ticks, agents, wall = run(n, args.ticks)
        rows = []
        for (role, name), (cpu, wait, slices, vol, invol) in sorted(sums.items()):
            per = ticks * (agents if role == "agent" else 1)
            if slices == 0:
                continue
            rows.append((role + (" (each)" if role == "agent" else ""), name, f"{cpu / 1e6 / per:.3f}",
                         f"{wait / 1e6 / per:.3f}", f"{slices / per:.2f}", f"{vol / per:.2f}", f"{invol / per:.2f}"))
        total = [sum(v[i] for v in sums.values()) / ticks for i in range(len(FIELDS))]
        rows.append(("all processes", "", f"{total[0] / 1e6:.2f}", f"{total[1] / 1e6:.2f}", f"{total[2]:.1f}",
                     f"{total[3]:.1f}", f"{total[4]:.1f}"))
        rows.append(("wall a tick", "", f"{1e3 * wall / ticks:.2f}", "", "", "", ""))
        table(f"lockstep n = {n}, complete, noise on, {ticks} ticks ({os.cpu_count()} cores): a tick, by thread"
              + (f"; ZENOH_RUNTIME={os.environ['ZENOH_RUNTIME']}" if os.environ.get("ZENOH_RUNTIME") else ""),
              ["process", "thread", "CPU ms", "waiting for a core ms", "wake-ups", "voluntary cs", "involuntary cs"],
              rows)


if __name__ == "__main__":
    main()
