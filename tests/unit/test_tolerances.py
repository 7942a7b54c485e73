"""The strict criterion follows the fused pose error the robots steer on."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from fleet.analysis import tolerances as T
from fleet.analysis.summary import evaluate, format_summary
from fleet.config_io import load_experiment, parse_experiment
from tests.conftest import experiment
from tracker_sim.calibration import fused_error

ROOT = Path(__file__).resolve().parents[2]
CIRCLE = {"kind": "circle", "hold_s": 5.0}


def _exp(**over):
    return parse_experiment(experiment(**{"criterion": CIRCLE, **over}))


@pytest.mark.parametrize("name", ["fig08_circle_complete", "fig10_circle_complete_avoidance",
                                  "fig11_ring_avoidance", "fig12_parallel_vision"])
def test_the_paper_configs_keep_the_papers_tolerances(name):
    exp = load_experiment(ROOT / "configs" / "paper" / f"{name}.yaml")
    tol = T.for_tracker(exp)
    assert (tol.centre, tol.radius, tol.spacing, tol.heading) == (0.05, 0.05, math.radians(5), math.radians(2))
    # derived (not set) and within the paper's, for its white tracker; fig12 sets its 2 deg (below)
    assert set(tol.how.values()) == ({"paper", "set"} if "parallel" in name else {"paper"})
    assert 0 < tol.error_xy < 0.006 and 0 < tol.error_theta < math.radians(1.0)


def test_the_parallel_vision_law_counts_the_velocity_its_estimator_fits():
    # law (18) turns by its neighbours' flow, fitted to their fused positions: the heading it
    # holds is off by more than the fused heading alone (fig12 keeps the paper's 2 deg by setting it)
    exp = load_experiment(ROOT / "configs" / "paper" / "fig12_parallel_vision.yaml")
    assert exp.criterion.heading_tol_deg == 2.0 and T.for_tracker(exp).how["heading"] == "set"
    free = exp.model_copy(update={"criterion": exp.criterion.model_copy(update={"heading_tol_deg": None})})
    tol = T.for_tracker(free)
    err = fused_error(free)
    degree = 2 * len(free.graph().edges) / free.robots.n
    assert tol.heading_error == pytest.approx(math.sqrt(err.theta ** 2 + (err.velocity / 0.2) ** 2 / degree))
    assert tol.heading == pytest.approx(3 * tol.heading_error) and tol.heading > math.radians(2.0)
    assert "velocities fitted to fused positions" in T.describe(tol.as_dict(), "parallel")


def test_the_default_tracker_widens_them_to_three_times_its_fused_error():
    exp = _exp(noise={"enabled": True})
    exy, eth, ev = fused_error(exp)
    assert 0 < ev < 0.05
    assert 0.01 < exy < 0.04 and math.radians(1) < eth < math.radians(4)  # the default's ~2 cm, ~2 deg
    tol = T.for_tracker(exp)
    r = exp.robots.speed / exp.law.omega0
    ec = math.hypot(exy, r * eth)
    assert tol.centre == tol.radius == pytest.approx(3 * ec)
    assert tol.spacing == pytest.approx(3 * math.sqrt(2) * ec / r)
    assert tol.heading == pytest.approx(3 * eth)
    line = T.describe(tol.as_dict(), "circle")
    assert f"centre spread < {3 * ec * 100:.1f} cm" in line and f"3 x the fused centre error {ec * 100:.1f} cm" in line


def test_fleet_sim_and_a_noise_free_tracker_keep_the_papers():
    noisy = _exp(noise={"enabled": True})
    for tol in (T.exact(noisy), T.for_tracker(_exp(noise={"enabled": False}))):
        assert (tol.centre, tol.spacing) == (0.05, math.radians(5)) and tol.error_xy == 0


def test_the_calibration_is_the_configurations_not_the_runs():
    # the seed draws the run's poses and noise; the tolerance is one figure for the configuration
    assert fused_error(_exp(seed=1, noise={"enabled": True})) == fused_error(_exp(seed=2, noise={"enabled": True}))
    # and it grows with the tracker's error
    worse = _exp(noise={"camera": {"bias_xy": 0.03, "correlated_xy": 0.04}})
    assert fused_error(worse)[0] > 1.5 * fused_error(_exp(noise={"enabled": True}))[0]


def test_a_set_tolerance_is_used_as_set_and_noise_factor_zero_is_the_papers():
    exp = _exp(noise={"enabled": True}, criterion={**CIRCLE, "center_tol": 0.07})
    tol = T.for_tracker(exp)
    assert tol.centre == 0.07 and tol.how["centre"] == "set" and tol.how["spacing"] == "noise"
    assert "centre as set in the criterion" in T.describe(tol.as_dict(), "circle")
    zero = T.for_tracker(_exp(noise={"enabled": True}, criterion={**CIRCLE, "noise_factor": 0}))
    assert (zero.centre, zero.spacing, zero.heading) == (0.05, math.radians(5), math.radians(2))


def test_a_tracker_too_coarse_for_the_formation_is_capped_and_said():
    exp = _exp(noise={"camera": {"bias_xy": 0.2, "bias_theta_deg": 20.0}})
    tol = T.for_tracker(exp)
    r, n = 1.0, exp.robots.n
    assert tol.centre == pytest.approx(r / 4) and tol.spacing == pytest.approx(2 * math.pi / n / 3)
    assert tol.how["centre"] == tol.how["spacing"] == "capped"
    assert "CAPPED" in T.describe(tol.as_dict(), "circle")


def _circle(n, offsets, t_end=20.0):
    """A balanced circle of radius 1 m whose robots each circle their own centre, off the common
    one by ``offsets`` (n, 2): what steering on biased fused poses makes of a formed fleet."""
    t = np.arange(0.0, t_end, 0.05)
    phase = 0.2 * t[:, None] + 2 * math.pi * np.arange(n)[None, :] / n
    xy = np.stack([np.cos(phase), np.sin(phase)], axis=-1) + offsets[None]
    theta = phase + math.pi / 2
    return t, xy, theta


def test_a_formed_fleet_on_noisy_poses_passes_and_a_formation_off_by_more_fails():
    exp = _exp(noise={"enabled": True}, duration_s=20.0)
    tol = T.for_tracker(exp)
    n = exp.robots.n
    formed = np.zeros((n, 2))  # one robot's centre twice the fused centre error off: within 3 x, past 5 cm
    formed[0, 0] = 2 * tol.centre_error
    formed -= formed.mean(axis=0)
    t, xy, theta = _circle(n, formed)
    noisy = evaluate(exp, t, xy, theta, tol=tol)
    assert noisy["formation_passed"], noisy["final"]
    assert noisy["final"]["centre_spread"] > 0.05
    assert not evaluate(exp, t, xy, theta)["formation_passed"]  # the paper's 5 cm calls it unformed
    # a robot whose centre is 2.5 tolerances off: not one circle, whatever the tracker
    off = formed.copy()
    off[0] += (2.5 * tol.centre, 0.0)
    t, xy, theta = _circle(n, off)
    assert not evaluate(exp, t, xy, theta, tol=tol)["formation_passed"]
    summary = evaluate(exp, t, xy, theta, tol=tol)
    assert "strict     centre spread <" in format_summary(summary)


def test_the_live_check_and_the_analysis_judge_with_the_same_tolerances():
    from fleet.run.progress import Progress

    exp = _exp(noise={"enabled": True})
    assert Progress(exp, "run").tolerances == T.for_tracker(exp)
