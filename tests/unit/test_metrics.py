import math

import numpy as np
import pytest

from fleet.analysis import metrics as M


def polygon(n, d=1, r=1.0, centre=(0.3, -0.2), ccw=True):
    """Robots i = 0..n-1 on a circle, ring-neighbour phase step -2 pi d / n (clockwise)."""
    phi = -2 * math.pi * d * np.arange(n) / n
    xy = np.array(centre) + r * np.stack([np.cos(phi), np.sin(phi)], 1)
    th = phi + (math.pi / 2 if ccw else -math.pi / 2)
    return xy, th


def test_order_parameter_extremes():
    assert M.order_parameter(np.full(4, 0.7)) == pytest.approx(1.0)
    assert M.order_parameter(2 * math.pi * np.arange(4) / 4) == pytest.approx(0.0, abs=1e-12)


def test_circle_fit_of_a_balanced_polygon():
    xy, th = polygon(5)
    fit = M.circle_fit(xy, th, 0.2, 0.2)
    assert fit.centre == pytest.approx([0.3, -0.2])
    assert fit.spread == pytest.approx(0, abs=1e-12)
    assert fit.radius == pytest.approx(1.0)
    assert fit.radius_error == pytest.approx(0, abs=1e-12)
    assert fit.spacing_error == pytest.approx(0, abs=1e-9)
    assert M.circle_ok(fit, 0.01, 0.01, 0.01)


@pytest.mark.parametrize("d", [1, 2, 3, 4])
def test_ring_polygon_reads_back_d(d):
    xy, th = polygon(5, d)
    fit = M.circle_fit(xy, th, 0.2, 0.2)
    got, dev = M.ring_polygon(fit.phases, 0.2)
    assert got == d and dev == pytest.approx(0, abs=1e-9)


def test_potential_counts_each_edge_twice():
    xy = np.array([[0.0, 0.0], [2.0, 0.0]])
    assert M.potential(xy, [(0, 1)], 0.5) == pytest.approx(2 * (0.25 + math.log(2)))


def test_min_distance_all_pairs_and_neighbours():
    xy = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 0.1]])
    assert M.min_distance(xy) == pytest.approx(0.1)
    assert M.min_distance(xy, [(0, 1)]) == pytest.approx(1.0)


def test_settling_time_is_last_entry():
    t = np.arange(6.0)
    assert M.settling_time(t, [0, 1, 0, 1, 1, 1]) == 3.0
    assert M.settling_time(t, [1, 1, 1, 1, 1, 1]) == 0.0
    assert M.settling_time(t, [1, 1, 1, 1, 1, 0]) is None


def test_vectorised_series_equals_the_per_instant_functions():
    rng = np.random.default_rng(5)
    xy = rng.uniform(-2, 2, (30, 6, 2))
    th = rng.uniform(-math.pi, math.pi, (30, 6))
    edges = [(0, 1), (1, 2), (2, 3), (3, 4), (4, 5), (5, 0)]
    s = M.series(xy, th, 0.2, 0.2, edges, 0.7)
    for k in range(30):
        fit = M.circle_fit(xy[k], th[k], 0.2, 0.2)
        assert s["R"][k] == pytest.approx(M.order_parameter(th[k]))
        assert s["heading_spread"][k] == pytest.approx(M.heading_spread(th[k]))
        assert s["min_distance"][k] == pytest.approx(M.min_distance(xy[k]))
        assert s["min_neighbour_distance"][k] == pytest.approx(M.min_distance(xy[k], edges))
        assert s["potential"][k] == pytest.approx(M.potential(xy[k], edges, 0.7))
        assert s["centre_spread"][k] == pytest.approx(fit.spread)
        assert s["radius"][k] == pytest.approx(fit.radius)
        assert s["radius_error"][k] == pytest.approx(fit.radius_error)
        assert s["spacing_error"][k] == pytest.approx(fit.spacing_error)


def test_first_hold_is_the_start_of_the_first_unbroken_stretch_of_hold_s():
    t = np.arange(0.0, 10.0, 0.5)
    ok = (t >= 2.0) & (t != 3.0)  # a one-sample break at 3 s
    assert M.first_hold(t, ok, 2.0) == 3.5 and M.first_hold(t, ok, 7.0) is None
    assert M.first_hold(t, np.zeros_like(t, bool), 0.5) is None


def _circle_then_apart(exp, t_formed, t_broken):
    """xy, theta of the experiment's robots: scattered, then its balanced circle (radius
    v/omega0, counter-clockwise), then scattered again."""
    n, r = exp.robots.count, exp.robots.speed / exp.law.omega0
    t = np.arange(0.0, 20.0, 0.05)
    a = 2 * np.pi * np.arange(n) / n
    rng = np.random.default_rng(3)
    xy = rng.uniform(-2, 2, (len(t), n, 2))
    theta = rng.uniform(-np.pi, np.pi, (len(t), n))
    on = (t >= t_formed) & (t < t_broken)
    xy[on] = r * np.stack([np.cos(a), np.sin(a)], axis=1)
    theta[on] = a + np.pi / 2
    return t, xy, theta


@pytest.mark.parametrize("stop_on_pass", [True, False])
def test_a_stop_on_pass_run_is_judged_on_its_first_hold_not_on_the_ticks_after(stop_on_pass):
    """A run that stops on pass runs on for however long its processes take to stop (longer on a
    slower machine): its verdict is the hold that stopped it. Without stop_on_pass the
    formation must hold to the end."""
    from fleet.analysis.summary import evaluate
    from fleet.config_io import parse_experiment
    from tests.conftest import experiment

    exp = parse_experiment(experiment(criterion={"kind": "circle", "stop_on_pass": stop_on_pass, "hold_s": 5.0}))
    t, xy, theta = _circle_then_apart(exp, 2.0, 9.0)  # held 7 s, then broken
    s = evaluate(exp, t, xy, theta)
    assert s["passed"] is stop_on_pass and s["formation_passed"] is stop_on_pass
    assert s["settling_time"] == (pytest.approx(2.0) if stop_on_pass else None)
    t, xy, theta = _circle_then_apart(exp, 2.0, 6.5)  # held 4.5 s: not enough either way
    assert not evaluate(exp, t, xy, theta)["passed"]


def test_a_sample_series_is_series_of_that_sample_asked_again_or_not():
    """The supervisor's criterion and its viewer share one SampleSeries: the same sample gives
    the very answer kept, any other float gives series() of the new sample."""
    from fleet.analysis.summary import SampleSeries, series
    from fleet.config_io import parse_experiment
    from tests.conftest import experiment

    exp = parse_experiment(experiment(robots={"count": 6}))
    of = SampleSeries(exp)
    rng = np.random.default_rng(2)
    xy, th = rng.uniform(-2, 2, (6, 2)), rng.uniform(-3, 3, 6)
    first = of(xy, th)
    assert of(xy.copy(), th.copy()) is first
    moved = xy.copy()
    moved[3, 0] = np.nextafter(moved[3, 0], 9.0)
    for sample in [(xy, th), (moved, th)]:
        got, want = of(*sample), series(exp, sample[0][None], sample[1][None])
        assert got.keys() == want.keys() and all(np.array_equal(got[k], want[k]) for k in want)
