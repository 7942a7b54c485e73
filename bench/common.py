"""What the benchmarks share: bench.perf's run shape (``config``) and the way to start the bare
lockstep loop's programs (bench.loop) and a router to run them on."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
TICKS = 401


def config(n: int, graph: str, mode: str, hz: float, noise: bool, ticks: int = TICKS, transport: str = "keys") -> dict:
    side = float(max(1.5, 0.45 * np.sqrt(n)))
    return {"name": f"perf-{mode}-{n}", "seed": 1, "duration_s": (ticks - 1) / hz,
            "robots": {"count": n, "random": {"area": [-side, side, -side, side], "min_separation": 0.4},
                       "on_contact": "pass"},  # the cost of the hot path, not whether bodies touch
            "topology": graph, "law": {"name": "circular-vision", "kappa": 0.05, "omega0": 0.2},
            "criterion": {"kind": "none", "allow_contact": True}, "noise": {"enabled": noise},
            "clock": {"mode": mode}, "tracker": {"pose_hz": hz, "transport": transport}}


def start_run(cfg: dict, d: str | Path) -> tuple[subprocess.Popen, Path]:
    """`fleet run` of cfg in folder d (its experiment file and its run folder there), its
    console on a pipe: (the process, the run folder)."""
    path = Path(d) / "exp.yaml"
    path.write_text(yaml.safe_dump(cfg))
    folder = Path(d) / "run"
    proc = subprocess.Popen([sys.executable, "-m", "fleet", "run", str(path), "--out", str(folder)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=ROOT)
    return proc, folder


def loop(name: str, *args) -> subprocess.Popen:
    """One of the bare loop's programs (bench.loop.<name>) with its arguments, its stdin and
    stdout piped (each says "ready" or "start" and reads stdin as its program's doc says)."""
    return subprocess.Popen([sys.executable, "-m", f"bench.loop.{name}", *map(str, args)], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True, cwd=ROOT)


def _router():
    """A router for the bare loop (bench.loop.router) and its TCP endpoint."""
    proc = loop("router", f"unixsock-stream//tmp/fleet-perf-{time.time_ns()}.sock")
    return proc, proc.stdout.readline().strip()
