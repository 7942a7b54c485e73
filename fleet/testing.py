"""fleet's pytest plugin: a lab's own tests of its laws and configs, in a few lines.

Registered with pytest's ``pytest11`` entry point, so any pytest in an environment that has
fleet installed has these fixtures; each is a function that runs an experiment and hands back
an ``Outcome``: the summary (as ``fleet analyze`` writes it, from the recording) and the
recording's truth as arrays.

    def test_pursuit_forms_its_polygon(fleet_sim, fleet_run):
        out = fleet_sim("pursuit.yaml")                        # fleet sim, in this process
        assert out.passed and abs(out.summary["final"]["radius"] - 1.0) < 0.05
        net = fleet_run("pursuit.yaml", sets={"duration_s": 60})  # router, tracker, one agent a robot
        assert net.exit_code in (0, 1) and net.xy.shape[1] == 5

- ``fleet_sim(config, sets=None)``: fleet sim, recorded to an MCAP in the test's tmp folder.
- ``fleet_run(config, sets=None, timeout_s=600)``: a networked ``fleet run`` in lockstep
  (real processes on loopback: a router, the tracker, one agent per robot).
- ``fleet_ros2(config, sets=None, timeout_s=600)``: ``fleet run`` against the ROS 2 test world
  (``fleet testworld``), for an experiment with ``world.kind: ros2``; skipped, saying why,
  without the ``[ros2]`` extra.

``sets`` maps dotted paths to values, as ``--set`` does (``{"law.params.k": 0.5}``).
"""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest


@dataclass
class Outcome:
    """What a run gave: its summary, verdict and exit code, and its recorded truth as arrays."""

    summary: dict
    exit_code: int
    mcap: Path
    ids: list[str]
    t: np.ndarray  # (T,) [s]
    xy: np.ndarray  # (T, n, 2) [m]
    theta: np.ndarray  # (T, n) [rad]
    v: np.ndarray | None  # (T, n) [m/s], the executed speeds
    folder: Path | None = None  # fleet run's run folder (logs/, summary.json)
    console: str = ""  # what the command printed
    counts: dict = field(default_factory=dict)  # fleet sim's counts, or each agent's by robot id

    @property
    def passed(self) -> bool:
        """The run's verdict passed: the criterion reached and held, no contact, no failure."""
        return self.exit_code == 0 and bool(self.summary.get("passed"))

    @property
    def failures(self) -> list[str]:
        return list(self.summary.get("failures", []))


def _sets_args(sets: dict | None) -> list[str]:
    return [f"{k}={json.dumps(v)}" for k, v in (sets or {}).items()]


def _outcome(mcap: Path, summary: dict, exit_code: int, **extra) -> Outcome:
    from fleet.analysis.report import load

    run = load(mcap)
    return Outcome(summary, exit_code, mcap, list(run.ids), run.t, run.xy, run.theta, run.v, **extra)


def run_sim(config, folder: Path, sets: dict | None = None) -> Outcome:
    """fleet sim of ``config`` recorded under ``folder``, analysed from its recording."""
    from fleet.analysis.recording import write_sim_result
    from fleet.analysis.report import analyze
    from fleet.config_io import load_experiment
    from fleet.sim import simulate

    config = Path(config)
    exp = load_experiment(config, sets=_sets_args(sets))
    result = simulate(exp)
    folder.mkdir(parents=True, exist_ok=True)
    mcap = write_sim_result(result, folder / f"{exp.name}.mcap", config.read_bytes())
    summary = analyze(mcap)  # the verdict fleet analyze gives the file
    return _outcome(mcap, summary, int(summary["exit_code"]), counts=result.counts)


def run_networked(config, folder: Path, sets: dict | None = None, timeout_s: float = 600.0,
                  lockstep: bool = True, env=None) -> Outcome:
    """``fleet run`` of ``config`` into ``folder`` (lockstep unless told otherwise), as a subprocess."""
    sets = dict(sets or {})
    if lockstep:
        sets.setdefault("clock.mode", "lockstep")
    argv = [sys.executable, "-m", "fleet", "run", str(config), "--out", str(folder)]
    for item in _sets_args(sets):
        argv += ["--set", item]
    p = subprocess.run(argv, capture_output=True, text=True, timeout=timeout_s, env=env)
    text = p.stdout + p.stderr
    summary_file = folder / "summary.json"
    if not summary_file.is_file():
        raise AssertionError(f"fleet run {config} left no summary (exit {p.returncode}):\n{text[-3000:]}")
    summary = json.loads(summary_file.read_text())
    return _outcome(folder / "run.mcap", summary, p.returncode, folder=folder, console=text,
                    counts=summary.get("agent_counts", {}))


def run_ros2(config, folder: Path, sets: dict | None = None, timeout_s: float = 600.0) -> Outcome:
    """``fleet run`` of a ros2 experiment against the ROS 2 test world started for it."""
    from fleet.config import resolve
    from fleet.config_io import load_experiment
    from tracker_sim.testworld.launch import TestWorld

    exp = resolve(load_experiment(Path(config), sets=_sets_args(sets)))
    if exp.world.kind != "ros2":
        raise pytest.UsageError(f"fleet_ros2: {config} has world.kind {exp.world.kind}; give a ros2 experiment")
    world = TestWorld(exp, folder / "testworld")
    try:
        return run_networked(config, folder / "run", sets, timeout_s, lockstep=False)
    finally:
        world.stop()


def _folders(tmp_path: Path):
    count = iter(range(1_000_000))
    return lambda name: tmp_path / f"{name}-{next(count)}"


@pytest.fixture
def fleet_sim(tmp_path):
    """Run an experiment in fleet sim: fleet_sim(config, sets=None) -> Outcome."""
    folder = _folders(tmp_path)
    return lambda config, sets=None: run_sim(config, folder("sim"), sets)


@pytest.fixture
def fleet_run(tmp_path):
    """Run an experiment networked, in lockstep: fleet_run(config, sets=None, timeout_s=600) -> Outcome."""
    folder = _folders(tmp_path)
    return lambda config, sets=None, timeout_s=600.0: run_networked(config, folder("run"), sets, timeout_s)


@pytest.fixture
def fleet_ros2(tmp_path):
    """Run a ros2 experiment against the ROS 2 test world: fleet_ros2(config, sets=None) -> Outcome."""
    try:
        import rclpy  # noqa: F401
    except ImportError as exc:
        pytest.skip(f"fleet_ros2 needs fleet's [ros2] extra (pip install 'fleet[ros2]'): {exc}")
    folder = _folders(tmp_path)
    return lambda config, sets=None, timeout_s=600.0: run_ros2(config, folder("ros2"), sets, timeout_s)
