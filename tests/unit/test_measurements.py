"""Pin the sign conventions of bearing (9), optical flow (10) and loom (11)."""

import math

import numpy as np
import pytest

from fleet.control.measurements import all_pairs, relative
from fleet.control.kinematics import arc_step


def test_bearing_points_from_i_to_j():
    # i at origin heading +x; j ahead -> 0, j to the left -> +pi/2, j behind -> -pi
    for (xj, yj), beta in [((1, 0), 0.0), ((0, 1), math.pi / 2), ((0, -1), -math.pi / 2), ((-1, 0), -math.pi)]:
        vis = relative([0, 0], 0.0, 0.0, 0.0, [xj, yj], 0.0, 0.0)
        assert float(vis.bearing) == pytest.approx(beta)


def test_bearing_is_body_frame():
    # i heading +y sees j at +y straight ahead
    vis = relative([0, 0], math.pi / 2, 0.0, 0.0, [0, 2], 0.0, 0.0)
    assert float(vis.bearing) == pytest.approx(0.0, abs=1e-12)
    assert float(vis.range) == pytest.approx(2.0)


def test_flow_includes_own_rotation():
    # a robot turning on the spot at omega sees a still neighbour drift at -omega
    vis = relative([0, 0], 0.3, 0.0, 0.7, [1, 1], 0.0, 0.0)
    assert float(vis.flow) == pytest.approx(-0.7)


def test_loom_positive_when_separating():
    # j ahead moving away faster than i follows
    vis = relative([0, 0], 0.0, 0.1, 0.0, [1, 0], 0.3, 0.0)
    assert float(vis.loom) == pytest.approx(0.2 / 1.0)
    vis = relative([0, 0], 0.0, 0.3, 0.0, [1, 0], 0.1, 0.0)
    assert float(vis.loom) < 0


def test_flow_and_loom_are_derivatives_along_trajectories():
    rng = np.random.default_rng(3)
    for _ in range(20):
        xy = rng.uniform(-1, 1, (2, 2))
        th = rng.uniform(-math.pi, math.pi, 2)
        v = np.array([0.2, 0.15])
        om = rng.uniform(-0.5, 0.5, 2)
        h = 1e-6
        vis0 = relative(xy[0], th[0], v[0], om[0], xy[1], v[1], th[1])
        x, y, t = arc_step(xy[:, 0], xy[:, 1], th, v, om, h)
        xm, ym, tm = arc_step(xy[:, 0], xy[:, 1], th, v, om, -h)
        vp = relative([x[0], y[0]], t[0], 0, 0, [x[1], y[1]], 0, t[1])
        vm = relative([xm[0], ym[0]], tm[0], 0, 0, [xm[1], ym[1]], 0, tm[1])
        dbeta = math.remainder(float(vp.bearing - vm.bearing), 2 * math.pi) / (2 * h)
        dl = float(vp.range - vm.range) / (2 * h)
        assert float(vis0.flow) == pytest.approx(dbeta, rel=1e-5, abs=1e-7)
        assert float(vis0.loom) == pytest.approx(dl / float(vis0.range), rel=1e-5, abs=1e-7)


def test_all_pairs_matches_relative_and_has_nan_diagonal():
    rng = np.random.default_rng(0)
    xy = rng.uniform(-1, 1, (4, 2))
    th = rng.uniform(-3, 3, 4)
    om = rng.uniform(-1, 1, 4)
    vis = all_pairs(xy, th, 0.2, om)
    assert np.all(np.isnan(np.diag(vis.bearing)))
    one = relative(xy[1], th[1], 0.2, om[1], xy[3], 0.2, th[3])
    assert vis.bearing[1, 3] == pytest.approx(float(one.bearing))
    assert vis.flow[1, 3] == pytest.approx(float(one.flow))
    assert vis.loom[1, 3] == pytest.approx(float(one.loom))
