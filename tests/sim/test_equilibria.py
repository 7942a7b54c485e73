"""The balanced circle's radius under avoidance (24), and the sign rule of (19), against the
reference simulator and the closed forms of fleet.control.equilibria."""

import math

import numpy as np
import pytest

from fleet.analysis.summary import evaluate, target_radius
from fleet.config_io import parse_experiment
from fleet.control.equilibria import circulant_sin_half, complete_graph_radius, critical_d0, ring_radius
from fleet.sim import simulate
from tests.conftest import experiment

AREA = {"area": [-1.5, 1.5, -1.5, 1.5], "min_separation": 0.4}


def test_the_closed_form_by_hand():
    # n = 7, complete, d0 = 1, kappa_p = 0.05, v = omega0 = 0.2: m = 6, S = sum 1/sin(pi k/7)
    s = sum(1 / math.sin(math.pi * k / 7) for k in range(1, 7))
    b = 2 * 0.05 * 6 - 4 * 0.2
    r = (-b + math.sqrt(b * b + 16 * 0.2 * 0.05 * 1.0 * s)) / (8 * 0.2)
    assert complete_graph_radius(7, 0.2, 0.2, 0.05, 1.0) == pytest.approx(r, abs=1e-12)
    assert r == pytest.approx(0.894, abs=5e-4)  # the radius fleet used to call a failure
    # d0* gives back v/omega0 (the paper's configs): 1.453 m for the pentagon, the side of the star on the ring
    d0 = critical_d0(1.0, circulant_sin_half(5, range(1, 5)))
    assert d0 == pytest.approx(1.4531, abs=1e-4)
    assert complete_graph_radius(5, 0.2, 0.2, 0.05, d0) == pytest.approx(1.0, abs=1e-12)
    assert ring_radius(5, 2, 0.2, 0.2, 0.1, 2 * math.sin(2 * math.pi / 5)) == pytest.approx(1.0, abs=1e-12)
    # clockwise circling gives the same radius (the law is mirror-symmetric)
    assert complete_graph_radius(7, 0.2, -0.2, 0.05, 1.0) == complete_graph_radius(7, 0.2, 0.2, 0.05, 1.0)


@pytest.mark.slow
@pytest.mark.parametrize("n,d0", [(5, 0.8), (5, 2.0), (7, 0.6), (7, 1.0)])
def test_the_balanced_circle_under_avoidance_has_the_closed_form_radius(n, d0):
    exp = parse_experiment(experiment(name="r", seed=1, duration_s=300.0, robots={"count": n, "random": AREA},
                                      avoidance={"enabled": True, "kappa_p": 0.05, "d0": d0},
                                      criterion={"kind": "circle"}))
    r = simulate(exp)
    s = evaluate(r.exp, r.t, r.xy, r.theta)
    expected = complete_graph_radius(n, 0.2, 0.2, 0.05, d0)
    assert abs(expected - 1.0) > 0.1  # a case where v/omega0 would be the wrong target
    assert s["final"]["radius"] == pytest.approx(expected, abs=1e-3)
    assert s["final"]["target_radius"] == pytest.approx(expected, abs=1e-9)
    assert s["passed"], s  # and the criterion, expecting that radius, calls it formed


def test_the_target_radius_follows_the_polygon_on_a_ring():
    # robots evenly spaced as the star {5/2} on the ring r1..r5: both neighbours 2 steps apart
    exp = parse_experiment(experiment(topology="ring", avoidance={"enabled": True, "kappa_p": 0.1, "d0": 1.2}))
    ph = np.array([0, 2, 4, 1, 3]) * 2 * math.pi / 5
    xy = 0.8 * np.stack([np.cos(ph), np.sin(ph)], axis=1)
    assert target_radius(exp, xy[None])[0] == pytest.approx(ring_radius(5, 2, 0.2, 0.2, 0.1, 1.2), abs=1e-12)
    order = np.arange(5) * 2 * math.pi / 5  # the plain pentagon {5/1}
    xy1 = 0.8 * np.stack([np.cos(order), np.sin(order)], axis=1)
    assert target_radius(exp, xy1[None])[0] == pytest.approx(ring_radius(5, 1, 0.2, 0.2, 0.1, 1.2), abs=1e-12)


@pytest.mark.parametrize("omega0,kappa", [(0.2, 0.05), (-0.2, -0.05)])
def test_law_19_forms_the_balanced_circle_in_either_sense(omega0, kappa):
    exp = parse_experiment(experiment(seed=2, duration_s=200.0, robots={"count": 5, "random": AREA},
                                      law={"name": "circular-vision", "kappa": kappa, "omega0": omega0},
                                      criterion={"kind": "circle"}))
    r = simulate(exp)
    s = evaluate(r.exp, r.t, r.xy, r.theta)
    assert s["passed"], s
    # and the sense of rotation is omega0's: every robot turns that way at the end
    assert np.all(np.sign(r.omega[-1]) == np.sign(omega0))


def test_the_wrong_sign_diverges_which_is_why_it_is_refused():
    from fleet.config import Law

    exp = parse_experiment(experiment(seed=2, duration_s=200.0, robots={"count": 5, "random": AREA},
                                      criterion={"kind": "circle"}))
    # model_construct skips the validator, to show what it protects against
    wrong = Law.model_construct(name="circular-vision", kappa=0.05, omega0=-0.2, form="no-division",
                                singular_eps=1e-3)
    r = simulate(exp.model_copy(update={"law": wrong}))
    s = evaluate(r.exp, r.t, r.xy, r.theta)
    assert not s["passed"] and s["final"]["centre_spread"] > 1.0
