"""What a Dask worker runs: one chunk of sweep points, with fleet sim (batched) or fleet run.

A chunk holds points of one batch structure (fleet.sim.simulate_batch runs them as one array
program). A point that fails is a row with its error, never a lost chunk. Networked points run
the real ``fleet run`` (router, tracker, one agent process per robot) in lockstep as a
subprocess, one at a time per worker; their recordings are kept under the sweep's runs/.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import yaml

from fleet.sweep.outcome import outcome
from fleet.sweep.spec import Point, experiment_of

RUN_TIMEOUT_S = 3600.0


def law_check(module: str, file: str, sha256: str) -> str | None:
    """On a worker: import the sweep's custom law as its points will (by its recorded file, or
    by name from the worker's path, where Client.upload_file puts it), checking its sha256; the
    reason it cannot be had, or None."""
    from fleet.control.custom import load_module
    from fleet.errors import ConfigError

    try:
        load_module(module, file, sha256)
    except ConfigError as exc:
        return str(exc)
    except Exception as exc:  # noqa: BLE001 - the module raised while importing: say what
        return f"importing {module} raised {type(exc).__name__}: {exc}"
    return None


def run_chunk(points: list[dict], networked: bool = False, runs_dir: str | None = None) -> list[dict]:
    pts = [Point.model_validate(p) for p in points]
    if networked:
        return [_networked(p, Path(runs_dir)) for p in pts]
    return _simulated(pts)


def _row(p: Point, mode: str, wall_s: float, result: dict | None, error: str = "") -> dict:
    return {"id": p.id, **{f"p.{k}": v for k, v in p.params.items()}, "mode": mode, "error": error,
            "wall_s": round(wall_s, 4), **(result or {})}


def _simulated(pts: list[Point]) -> list[dict]:
    from fleet.sim import simulate_batch

    t0 = time.perf_counter()
    try:
        exps = [experiment_of(p) for p in pts]
        results = simulate_batch(exps)
    except Exception as exc:  # noqa: BLE001 - a bad batch falls back to one point at a time
        if len(pts) == 1:
            return [_row(pts[0], "sim", time.perf_counter() - t0, None, f"{type(exc).__name__}: {exc}")]
        return [row for p in pts for row in _simulated([p])]
    share = (time.perf_counter() - t0) / len(pts)  # the batch's wall time, shared out
    return [_row(p, "sim", share, outcome(r.exp, r.t, r.xy, r.theta, r.counts, r.contacts, r.v)) for p, r in zip(pts, results)]


def _networked(p: Point, runs_dir: Path) -> dict:
    from fleet.analysis.report import load, recording_state, tolerances_of
    from fleet.analysis.wholeness import WHOLE

    t0 = time.perf_counter()
    doc = json.loads(json.dumps(p.experiment))
    doc.setdefault("clock", {})["mode"] = "lockstep"  # deterministic, as fast as the network allows
    folder = runs_dir / p.id
    cfg = runs_dir / f"{p.id}.yaml"
    runs_dir.mkdir(parents=True, exist_ok=True)
    cfg.write_text(yaml.safe_dump(doc, sort_keys=False))
    if folder.exists():  # a run cut short by an interrupted sweep: run it again
        shutil.rmtree(folder)
    try:
        proc = subprocess.run([sys.executable, "-m", "fleet", "run", str(cfg), "--out", str(folder), "--quiet"],
                              capture_output=True, text=True, timeout=RUN_TIMEOUT_S,
                              env={**os.environ, "PYTHONUNBUFFERED": "1"})
    except subprocess.TimeoutExpired:
        return _row(p, "run", time.perf_counter() - t0, None, f"fleet run timed out after {RUN_TIMEOUT_S:g} s")
    summary_path = folder / "summary.json"
    if proc.returncode not in (0, 1) or not summary_path.is_file():
        tail = (proc.stderr or proc.stdout).strip().splitlines()[-1:] or [""]
        return _row(p, "run", time.perf_counter() - t0, None, f"fleet run exit {proc.returncode}: {tail[0][:300]}")
    summary = json.loads(summary_path.read_text())
    run = load(folder / "run.mcap")
    counts = dict(summary.get("tracker_counts") or {})
    agents = [c for c in (summary.get("agent_counts") or {}).values() if isinstance(c, dict)]
    active = [c.get("safety_active") for c in agents]
    if any(a is not None for a in active):
        counts["safety_active"] = sum(a or 0 for a in active)
    res = outcome(experiment_of(p), run.t, run.xy, run.theta, counts, run.contacts, run.v, tolerances_of(run),
                  agents)  # each agent's counts: their deadlocks
    res["run_exit"] = proc.returncode  # 1: ran, criterion not met (or a process died: see the run)
    res["cmd_missing"] = summary.get("tracker_counts", {}).get("cmd_missing")
    res["run_dir"] = folder.name  # under the sweep's runs folder: no machine's absolute path in a row
    # no file fools a row either: a recording that is not whole, or ends before the run did, never passes
    res["recording"] = recording_state(run)
    if res["recording"] != WHOLE:
        res["passed"] = False
    return _row(p, "run", time.perf_counter() - t0, res)
