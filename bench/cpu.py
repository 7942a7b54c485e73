"""Where a run's CPU goes: python -m bench.cpu [N] [--transport keys|view] [--hz HZ].

Runs one lockstep `fleet run` (complete graph, noise on, 401 ticks) and samples every process
of it (router, tracker, agents, supervisor: /proc/<pid>/stat, user + system time) until each
exits, then prints CPU milliseconds a tick by role beside the wall time a tick. When the sum
over processes divided by the cores is close to the wall time a tick, the run is CPU-bound:
the only way to go faster is less work per tick, not less waiting.
"""

from __future__ import annotations

import argparse
import os

from bench.common import config
from bench.roles import sample
from bench.run import table

def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("n", nargs="?", type=int, default=5)
    ap.add_argument("--transport", default="auto")
    ap.add_argument("--ticks", type=int, default=401)
    args = ap.parse_args()
    cfg = config(args.n, "complete", "lockstep", 20.0, True, ticks=args.ticks, transport=args.transport)
    used, ticks, wall = sample(cfg)[:3]
    roles: dict[str, float] = {}
    for k, c in used.items():
        role = "agents (all)" if k.startswith("agent-") else ("routers" if k.startswith("router") else k)
        roles[role] = roles.get(role, 0.0) + c
    total = sum(roles.values())
    rows = [(role, f"{1e3 * c / ticks:.2f}", f"{100 * c / total:.0f} %") for role, c in sorted(roles.items())]
    rows.append(("all processes", f"{1e3 * total / ticks:.2f}", "100 %"))
    rows.append((f"wall a tick (alive -> summary) x {os.cpu_count()} cores", f"{1e3 * wall * os.cpu_count() / ticks:.2f}", ""))
    table(f"CPU a tick by process, lockstep n = {args.n}, complete, noise on, {ticks} ticks",
          ["process", "CPU ms/tick", "share"], rows)


if __name__ == "__main__":
    main()
