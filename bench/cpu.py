"""Where a run's CPU goes: python -m bench.cpu [N] [--transport keys|view] [--hz HZ].

Runs one lockstep `fleet run` (complete graph, noise on, 401 ticks) and samples every process
of it (router, tracker, agents, supervisor: /proc/<pid>/stat, user + system time) until each
exits, then prints CPU milliseconds a tick by role beside the wall time a tick. When the sum
over processes divided by the cores is close to the wall time a tick, the run is CPU-bound:
the only way to go faster is less work per tick, not less waiting.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

from bench.perf import config
from bench.run import table

TICK_S = os.sysconf("SC_CLK_TCK")


def cpu_s(pid: int) -> float | None:
    try:
        f = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return (int(f[11]) + int(f[12])) / TICK_S  # utime, stime


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("n", nargs="?", type=int, default=5)
    ap.add_argument("--transport", default="auto")
    ap.add_argument("--ticks", type=int, default=401)
    args = ap.parse_args()
    cfg = config(args.n, "complete", "lockstep", 20.0, True, ticks=args.ticks, transport=args.transport)
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "exp.yaml"
        path.write_text(yaml.safe_dump(cfg))
        folder = Path(d) / "run"
        proc = subprocess.Popen([sys.executable, "-m", "fleet", "run", str(path), "--out", str(folder)],
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        last: dict[str, float] = {}
        pids: dict[str, int] = {}
        alive_at = end_at = None
        os.set_blocking(proc.stdout.fileno(), False)
        while proc.poll() is None:
            for line in iter(proc.stdout.readline, ""):
                if "are alive" in line:
                    alive_at = time.monotonic()
                    base = {k: cpu_s(p) or 0.0 for k, p in pids.items()}
                    base["supervisor"] = cpu_s(proc.pid) or 0.0
                if line.startswith("recorded "):
                    end_at = time.monotonic()
            if not pids and (folder / "pids.json").exists():
                try:
                    pids = json.loads((folder / "pids.json").read_text())
                except ValueError:
                    pids = {}
            for k, p in list(pids.items()) + [("supervisor", proc.pid)]:
                c = cpu_s(p)
                if c is not None:
                    last[k] = c
            time.sleep(0.05)  # a sampling period, not a synchronisation
        summary = json.loads((folder / "summary.json").read_text())
    ticks = summary["tracker_counts"]["ticks"]
    roles: dict[str, float] = {}
    for k, c in last.items():
        role = "agents (all)" if k.startswith("agent-") else ("routers" if k.startswith("router") else k)
        roles[role] = roles.get(role, 0.0) + c - base.get(k, 0.0)
    wall = (end_at - alive_at) if alive_at and end_at else float("nan")
    total = sum(roles.values())
    rows = [(role, f"{1e3 * c / ticks:.2f}", f"{100 * c / total:.0f} %") for role, c in sorted(roles.items())]
    rows.append(("all processes", f"{1e3 * total / ticks:.2f}", "100 %"))
    rows.append((f"wall a tick (alive -> summary) x {os.cpu_count()} cores", f"{1e3 * wall * os.cpu_count() / ticks:.2f}", ""))
    table(f"CPU a tick by process, lockstep n = {args.n}, complete, noise on, {ticks} ticks",
          ["process", "CPU ms/tick", "share"], rows)


if __name__ == "__main__":
    main()
