"""The paper's claims, checked in the reference simulator."""

import math

import numpy as np
import pytest

from fleet.analysis import metrics as M
from fleet.config_io import parse_experiment
from fleet.sim import simulate
from fleet.analysis.summary import evaluate
from tests.conftest import experiment

AREA = {"area": [-1, 1, -1, 1], "min_separation": 0.3}
HALF = {**AREA, "heading": [-1.5, 1.5]}


@pytest.mark.parametrize("topology", ["complete", "ring", "path"])
@pytest.mark.parametrize("law,kappa", [("parallel-heading", -0.3), ("parallel-normalized", -0.2), ("parallel-vision", -1.0)])
@pytest.mark.slow
def test_theorem1_parallel_consensus_from_a_half_circle(topology, law, kappa):
    for seed in range(3):
        exp = parse_experiment(experiment(seed=seed, duration_s=120, topology=topology,
                                          robots={"count": 5, "random": HALF}, law={"name": law, "kappa": kappa}))
        r = simulate(exp)
        assert M.heading_spread(r.theta[-1]) < math.radians(1.0), (seed, M.heading_spread(r.theta[-1]))


def test_printed_eq18_converges_for_small_gain_and_never_nan():
    # (18) as printed, evaluated with the flow of the previous command, is a lagged algebraic
    # loop with loop gain kappa*q_x / (1 + kappa*q_x): fine for small |kappa|, it saturates and
    # stalls for kappa = -1 where the division-free form converges at once.
    def run(kappa, form):
        exp = parse_experiment(experiment(duration_s=120, robots={"count": 5, "random": HALF}, integrator="zoh",
                                          law={"name": "parallel-vision", "kappa": kappa, "form": form}))
        return simulate(exp)

    small = run(-0.3, "printed")
    assert np.all(np.isfinite(small.omega))
    assert M.heading_spread(small.theta[-1]) < math.radians(1.0)
    big = run(-1.0, "printed")
    assert np.all(np.isfinite(big.omega)) and big.counts["saturated"] > 0
    assert M.heading_spread(run(-1.0, "no-division").theta[-1]) < math.radians(0.1)


@pytest.mark.parametrize("n", [3, 4, 5, 6, 7])
def test_theorem2_balanced_circle_on_complete_graph(n):
    exp = parse_experiment(experiment(seed=n, duration_s=200, robots={"count": n, "random": AREA}))
    r = simulate(exp)
    fit = M.circle_fit(r.xy[-1], r.theta[-1], 0.2, 0.2)
    assert fit.spread < 0.03 and fit.radius_error < 0.03  # one circle of radius v/omega0 = 1 m
    assert fit.spacing_error < math.radians(3)  # evenly spaced
    assert M.order_parameter(r.theta[-1]) < 0.01  # |p| = 0


def test_circular_heading_law_balances_phases():
    exp = parse_experiment(experiment(duration_s=100, law={"name": "circular-heading", "kappa": 0.1, "omega0": 0.2}))
    r = simulate(exp)
    assert M.order_parameter(r.theta[-1]) < 1e-3


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_theorem3_five_ring_ends_in_a_star_polygon(seed):
    exp = parse_experiment(experiment(seed=seed, duration_s=300, topology="ring", robots={"count": 5, "random": AREA},
                                      avoidance={"enabled": True, "kappa_p": 0.05, "d0": 1.902}))
    r = simulate(exp)
    fit = M.circle_fit(r.xy[-1], r.theta[-1], 0.2, 0.2)
    d, dev = M.ring_polygon(fit.phases, 0.2)
    assert d in (2, 3), d  # {5/2} or {5/3}: the same star, opposite orderings
    assert dev < math.radians(5)
    assert fit.spread < 0.05


@pytest.mark.slow
def test_avoidance_keeps_neighbours_apart():
    worst = {}
    for enabled in (False, True):
        mins = []
        for seed in range(4):
            exp = parse_experiment(experiment(seed=seed, duration_s=100, robots={"count": 5, "random": AREA},
                                              avoidance={"enabled": enabled, "kappa_p": 0.05, "d0": 1.454}))
            r = simulate(exp)
            mins.append(min(M.min_distance(x) for x in r.xy))
        worst[enabled] = min(mins)
    assert worst[True] > 0.2  # Scarabs are 0.2 m long
    assert worst[True] > 2 * worst[False]


def _energy_rises(kappa1, kp, d0, topology, seed):
    """Does w = -kappa1/2 <v, L v> + kappa_p sum_i f_i (eq. 38) ever rise along (23)?"""
    exp = parse_experiment(experiment(seed=seed, duration_s=30, dt_s=0.01, topology=topology,
                                      robots={"count": 5, "random": HALF, "omega_max": 100.0},
                                      law={"name": "parallel-heading", "kappa": kappa1},
                                      avoidance={"enabled": True, "kappa_p": kp, "d0": d0}))
    r = simulate(exp)
    g = exp.graph()
    lap = g.laplacian()
    v = np.stack([np.cos(r.theta), np.sin(r.theta)], axis=-1)
    w = -kappa1 / 2 * np.einsum("tik,ij,tjk->t", v, lap, v) + kp * np.array(
        [M.potential(xy, g.edges, d0) for xy in r.xy])
    return bool(np.any(np.diff(w) > 1e-9 * max(1.0, abs(w[0])))), w


@pytest.mark.parametrize("topology", ["ring", "path"])
@pytest.mark.slow
def test_theorem4_energy_decreases_under_eq23_at_the_strong_alignment_gain(topology):
    for seed in range(3):
        rises, w = _energy_rises(-0.5, 0.1, 0.6, topology, seed)
        assert not rises and w[-1] < w[0]


@pytest.mark.slow
def test_theorem4_energy_is_not_monotone_at_every_gain():
    # measured, as the proof's gap suggests (docs/paper-notes.md): kappa1 = -0.1, kappa_p = 0.05,
    # d0 = 1 m rises in 4 of 10 ring runs (python -m bench.claims theorem4)
    assert sum(_energy_rises(-0.1, 0.05, 1.0, "ring", seed)[0] for seed in range(10)) >= 2


def test_fig9_potential_rises_less_with_avoidance():
    rises = {}
    for enabled in (False, True):
        exp = parse_experiment(experiment(seed=3, duration_s=100, robots={"count": 5, "random": AREA},
                                          avoidance={"enabled": enabled, "kappa_p": 0.05, "d0": 1.454}))
        r = simulate(exp)
        rises[enabled] = evaluate(r.exp, r.t, r.xy, r.theta)["potential_max_rise"]
    assert rises[True] < rises[False] / 3


def test_simulation_is_deterministic():
    exp = parse_experiment(experiment(duration_s=20))
    a, b = simulate(exp), simulate(exp)
    assert np.array_equal(a.xy, b.xy) and np.array_equal(a.theta, b.theta)


def test_zoh_and_rk4_agree_closely():
    a = simulate(parse_experiment(experiment(duration_s=30, integrator="rk4", dt_s=0.01)))
    b = simulate(parse_experiment(experiment(duration_s=30, integrator="zoh", dt_s=0.01)))
    assert np.max(np.abs(a.xy - b.xy)) < 0.02
