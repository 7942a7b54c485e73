"""fleet analyze's plots: the paper's snapshot moments, names after the run, an animation,
and `--at` parsed with a clear error."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from fleet.analysis import plots
from fleet.analysis.recording import write_sim_result
from fleet.analysis.report import load
from fleet.config_io import parse_experiment
from fleet.sim import simulate
from tests.conftest import experiment

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def sim_file(tmp_path_factory):
    exp = parse_experiment(experiment(name="snap", duration_s=30.0, plots={"at": [0, 2, 11, 25]}))
    return write_sim_result(simulate(exp), tmp_path_factory.mktemp("p") / "run.mcap")


def test_snapshots_at_the_experiment_times_or_the_ones_asked(sim_file):
    run = load(sim_file)
    assert [run.t[k] for k in plots.moments(run)] == pytest.approx([0, 2, 11, 25])
    assert [run.t[k] for k in plots.moments(run, [5, 30])] == pytest.approx([5, 30])


def test_files_are_named_after_the_run_and_an_animation_is_written(sim_file, tmp_path):
    files = plots.plot(sim_file, tmp_path)
    assert [p.name for p in files] == ["snap-trajectories.png", "snap-metrics.png", "snap-potential.png"]
    assert all(p.stat().st_size > 10_000 for p in files)
    video = plots.animate(load(sim_file), "snap", tmp_path, seconds=1.0, fps=4)
    assert video.stat().st_size > 10_000 and video.suffix in (".gif", ".mp4")


def test_a_wide_formation_gets_stacked_panels(tmp_path):
    from fleet.config_io import load_experiment

    exp = load_experiment(ROOT / "configs" / "paper" / "fig12_parallel_vision.yaml")  # a 13 m x 3 m strip
    path = write_sim_result(simulate(exp), tmp_path / "w.mcap")
    import matplotlib.image as mpimg

    png = plots.trajectories(load(path), "wide", tmp_path)
    h, w = mpimg.imread(png).shape[:2]
    assert h > 0.8 * w  # four full-width rows, not a 13 m x 3 m strip of tiny squares


def test_bad_at_is_a_clear_error(sim_file):
    out = subprocess.run([sys.executable, "-m", "fleet", "analyze", str(sim_file), "--at", "0,two"],
                         capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 2 and "--at" in out.stderr and "Traceback" not in out.stderr


def test_plot_times_after_the_end_are_left_out(sim_file):
    run = load(sim_file)
    assert [run.t[k] for k in plots.moments(run, [0, 11, 25, 80])] == pytest.approx([0, 11, 25])
    assert len(plots.moments(run, [100])) == 4  # none inside: the default four
    # moments that stop before half the run (Fig. 8's 25 s of 150 s) get the end as a last panel
    assert [run.t[k] for k in plots.moments(run, [0, 2, 11])] == pytest.approx([0, 2, 11, run.t[-1]])
