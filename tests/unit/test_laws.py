"""Closed forms, sign conventions and the (18) == (12) equivalence."""

import math

import numpy as np
import pytest

from fleet.control import laws
from fleet.control.measurements import all_pairs, relative
from fleet.control.graph import make_graph


def random_state(rng, n):
    xy = rng.uniform(-2, 2, (n, 2))
    th = rng.uniform(-math.pi, math.pi, n)
    return xy, th


def test_kuramoto_two_robots_closed_form():
    adj = make_graph("complete", 2).adjacency()
    om = laws.parallel_heading(np.array([0.5, -0.2]), adj, -0.3)
    assert om == pytest.approx([-0.3 * math.sin(0.7), -0.3 * math.sin(-0.7)])
    # kappa < 0 turns each robot towards the other's heading
    assert om[0] < 0 < om[1]


def test_normalized_law_divides_by_range():
    adj = make_graph("complete", 2).adjacency()
    xy = np.array([[0.0, 0.0], [2.0, 0.0]])
    vis = all_pairs(xy, np.zeros(2), 0.2, np.zeros(2))
    om = laws.parallel_normalized(np.array([0.5, -0.2]), vis.range, adj, -0.3)
    assert om[0] == pytest.approx(-0.3 * math.sin(0.7) / 2.0)


def test_circular_vision_two_robots_closed_form():
    # robot facing its only neighbour: beta = 0, cos = 1 -> omega0 - kappa
    vis = relative([0, 0], 0.0, 0.2, 0.0, [1, 0], 0.2, 0.0)
    om = laws.circular_vision(np.array([vis.bearing]), np.ones(1), 0.05, 0.2)
    assert float(om) == pytest.approx(0.15)
    # neighbour behind: cos = -1 -> omega0 + kappa (turns faster, closes the gap in phase)
    vis = relative([0, 0], 0.0, 0.2, 0.0, [-1, 0], 0.2, 0.0)
    assert float(laws.circular_vision(np.array([vis.bearing]), np.ones(1), 0.05, 0.2)) == pytest.approx(0.25)


def test_circular_vision_is_omega0_on_a_balanced_polygon():
    n, r, w0 = 5, 1.0, 0.2
    phi = 2 * math.pi * np.arange(n) / n
    xy = r * np.stack([np.cos(phi), np.sin(phi)], 1)
    th = phi + math.pi / 2  # counter-clockwise tangent
    vis = all_pairs(xy, th, 0.2, np.full(n, w0))
    adj = make_graph("complete", n).adjacency()
    assert laws.circular_vision(vis.bearing, adj, 0.05, w0) == pytest.approx(np.full(n, w0), abs=1e-12)


def test_circular_heading_balanced_phases_give_omega0():
    n = 4
    th = 2 * math.pi * np.arange(n) / n
    adj = make_graph("complete", n).adjacency()
    assert laws.circular_heading(th, adj, 0.1, 0.2) == pytest.approx(np.full(n, 0.2), abs=1e-12)


def test_avoidance_sign_turns_away_when_close_and_towards_when_far():
    d0 = 0.5
    # neighbour on the left (beta = +pi/2)
    close = laws.avoidance(np.array([math.pi / 2]), np.array([0.2]), np.ones(1), 0.1, d0)
    far = laws.avoidance(np.array([math.pi / 2]), np.array([2.0]), np.ones(1), 0.1, d0)
    assert close < 0 < far  # right turn away, left turn towards
    assert laws.avoidance(np.array([1.0]), np.array([d0]), np.ones(1), 0.1, d0) == pytest.approx(0.0)


def test_potential_gradient_is_derivative_of_pair_potential():
    ls = np.linspace(0.1, 3, 50)
    h = 1e-6
    numeric = (laws.pair_potential(ls + h, 0.7) - laws.pair_potential(ls - h, 0.7)) / (2 * h)
    assert laws.potential_gradient_norm(ls, 0.7) == pytest.approx(numeric, rel=1e-6)
    assert laws.pair_potential(ls, 0.7).argmin() == np.abs(ls - 0.7).argmin()


def test_eq18_equals_eq12_with_gain_times_speed():
    rng = np.random.default_rng(18)
    for trial in range(200):
        n = int(rng.integers(2, 8))
        kind = ["complete", "ring", "path", "star"][trial % 4] if n >= 3 else "complete"
        adj = make_graph(kind, n).adjacency()
        xy, th = random_state(rng, n)
        speed = float(rng.uniform(0.05, 1.0))
        kappa = -float(rng.uniform(0.1, 2.0))
        ranges = all_pairs(xy, th, speed, np.zeros(n)).range
        om12 = laws.parallel_normalized(th, ranges, adj, kappa * speed)
        # printed form, with the flow measured while turning at its own answer (the fixed point)
        vis = all_pairs(xy, th, speed, om12)
        printed = laws.parallel_vision_printed(vis.bearing, vis.flow, vis.loom, adj, kappa, 1e9, eps=1e-12)
        ok = ~printed.singular
        assert printed.omega[ok] == pytest.approx(om12[ok], abs=1e-9, rel=1e-9)
        # denominator-free form: equals (12) whatever the robot is turning at
        om_self = rng.uniform(-1.5, 1.5, n)
        vis = all_pairs(xy, th, speed, om_self)
        nodiv = laws.parallel_vision(vis.bearing, vis.flow, vis.loom, adj, kappa, om_self)
        assert nodiv == pytest.approx(om12, abs=1e-9, rel=1e-9)


def test_eq18_singular_denominator_is_saturated_not_nan():
    # 1 + kappa * cos(beta) = 0 with kappa = -1 and the neighbour straight ahead
    beta = np.array([0.0])
    out = laws.parallel_vision_printed(beta, np.array([0.3]), np.array([0.1]), np.ones(1), -1.0, 1.5)
    assert bool(out.singular) and np.isfinite(out.omega) and abs(float(out.omega)) == 1.5
    out = laws.parallel_vision_printed(beta, np.array([0.0]), np.array([0.0]), np.ones(1), -1.0 + 1e-5, 1.5)
    assert bool(out.singular) and np.isfinite(out.omega)


def _rotate(xy, th, ang, shift):
    c, s = math.cos(ang), math.sin(ang)
    rot = np.array([[c, -s], [s, c]])
    return xy @ rot.T + shift, th + ang


@pytest.mark.parametrize("law", ["parallel-heading", "parallel-normalized", "parallel-vision", "printed",
                                 "circular-heading", "circular-vision", "avoidance"])
def test_every_law_is_coordinate_free(law):
    rng = np.random.default_rng(7)
    adj = make_graph("ring", 6).adjacency()
    om_self = rng.uniform(-1, 1, 6)

    def evaluate(xy, th):
        vis = all_pairs(xy, th, 0.2, om_self)
        return {
            "parallel-heading": lambda: laws.parallel_heading(th, adj, -0.5),
            "parallel-normalized": lambda: laws.parallel_normalized(th, vis.range, adj, -0.5),
            "parallel-vision": lambda: laws.parallel_vision(vis.bearing, vis.flow, vis.loom, adj, -0.5, om_self),
            "printed": lambda: laws.parallel_vision_printed(vis.bearing, vis.flow, vis.loom, adj, -0.5, 1.5).omega,
            "circular-heading": lambda: laws.circular_heading(th, adj, 0.1, 0.2),
            "circular-vision": lambda: laws.circular_vision(vis.bearing, adj, 0.1, 0.2),
            "avoidance": lambda: laws.avoidance(vis.bearing, vis.range, adj, 0.1, 0.5),
        }[law]()

    for _ in range(10):
        xy, th = random_state(rng, 6)
        xy2, th2 = _rotate(xy, th, rng.uniform(-3, 3), rng.uniform(-5, 5, 2))
        assert evaluate(xy2, th2) == pytest.approx(evaluate(xy, th), abs=1e-9)


def test_saturation_clips_to_limits():
    v, om = laws.saturate(np.array([-0.1, 0.1, 0.5]), np.array([-3.0, 0.4, 2.0]), 0.2, 1.5)
    assert list(v) == [0.0, 0.1, 0.2]
    assert list(om) == [-1.5, 0.4, 1.5]


def test_weight_zero_entries_are_ignored_even_if_nan():
    beta = np.array([np.nan, 0.0])
    assert laws.circular_vision(beta, np.array([0.0, 1.0]), 0.1, 0.2) == pytest.approx(0.1)


@pytest.mark.parametrize("graph", ["complete", "ring"])
def test_position_forms_equal_the_bearing_forms(graph):
    """fleet.sim evaluates (22) from offsets (no angles), and (19) on pair_bearings; the agents
    from bearings. The same law: (22) equal to rounding, the bearings bit for bit all_pairs',
    batched or not, with the same signs."""
    from fleet.control.measurements import offsets, pair_bearings

    rng = np.random.default_rng(11)
    adj = make_graph(graph, 7).adjacency()
    xy = rng.uniform(-2, 2, (4, 7, 2))
    th = rng.uniform(-math.pi, math.pi, (4, 7))
    d0 = np.array([0.3, 0.5, 0.8, 1.2]).reshape(4, 1, 1)
    vis = all_pairs(xy, th, 0.2, 0.0, rates=False)
    off = offsets(xy)
    bearing, rng_ = pair_bearings(xy, th, ranges=True)
    assert np.array_equal(bearing, vis.bearing, equal_nan=True) and np.array_equal(rng_, vis.range, equal_nan=True)
    circ = laws.circular_vision(bearing, adj, 0.1, 0.2)
    avoid = laws.avoidance_xy(off, th, adj, 0.1, d0)
    np.testing.assert_allclose(avoid, laws.avoidance(vis.bearing, vis.range, adj, 0.1, d0), rtol=0, atol=1e-12)
    # one experiment alone gives the batch's row to the bit (tests/sim/test_batch.py relies on it)
    assert np.array_equal(laws.circular_vision(pair_bearings(xy[2], th[2])[0], adj, 0.1, 0.2), circ[2])
    assert np.array_equal(laws.avoidance_xy(offsets(xy[2]), th[2], adj, 0.1, 0.8), avoid[2])


def test_avoidance_position_form_turns_away_inside_d0():
    """j dead to i's left (beta = +pi/2): inside d0 the term turns i right (negative), beyond it left."""
    from fleet.control.measurements import offsets

    adj = make_graph("complete", 2).adjacency()
    for dist, sign in ((0.2, -1), (2.0, +1)):
        off = offsets(np.array([[0.0, 0.0], [0.0, dist]]))
        alpha = laws.avoidance_xy(off, np.zeros(2), adj, 0.1, 0.5)
        assert np.sign(alpha[0]) == sign
