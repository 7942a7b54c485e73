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
