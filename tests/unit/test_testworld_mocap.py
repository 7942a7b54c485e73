"""The ROS 2 test world's mocap reports every body at its frame's capture instant (pure maths)."""

import math

import numpy as np

from fleet.control.kinematics import arc_step
from tracker_sim.testworld.mocap import pose_at


def _arc_samples(v=0.2, om=0.4, th0=3.0, every_ns=40_000_000, n=6):
    """Truth every 40 ms (the test world's robots publish at 25 Hz) along one exact arc."""
    out, x, y, th = [], 0.5, -0.2, th0
    for k in range(n):
        out.append((k * every_ns, x, y, math.remainder(th, math.tau)))
        xs, ys, ths = arc_step(np.array([x]), np.array([y]), np.array([th]), np.array([v]), np.array([om]), 0.04)
        x, y, th = float(xs[0]), float(ys[0]), float(ths[0])
    return out


def _exact(t_ns, v=0.2, om=0.4, th0=3.0):
    xs, ys, ths = arc_step(np.array([0.5]), np.array([-0.2]), np.array([th0]), np.array([v]), np.array([om]),
                           t_ns / 1e9)
    return float(xs[0]), float(ys[0]), math.remainder(float(ths[0]), math.tau)


def test_between_samples_and_ahead_of_the_newest_the_pose_is_the_arc_to_the_chord():
    h = _arc_samples()
    # heading 3.0 + 0.4 t crosses +pi at ~0.35 s: the samples wrap, the interpolation must not
    for t_ns in (10_000_000, 60_000_000, 130_000_000, 199_000_000, 215_000_000, 225_000_000):
        x, y, th = pose_at(h, t_ns)
        ex, ey, eth = _exact(t_ns)
        # the chord's sagitta: ~1e-5 m between samples, v omega tau (tau + 40 ms) / 2 = 6.5e-5 m
        # 25 ms ahead; a twentieth of the mocap's noise (2 mm) either way
        assert math.hypot(x - ex, y - ey) < 1e-4, t_ns
        assert abs(math.remainder(th - eth, math.tau)) < 1e-9, t_ns


def test_the_heading_interpolates_the_short_way_across_pi():
    h = [(0, 0.0, 0.0, math.pi - 0.01), (10, 0.0, 0.0, -math.pi + 0.01)]
    _, _, th = pose_at(h, 5)
    assert abs(abs(th) - math.pi) < 1e-12  # not 0: the long way round


def test_a_sample_at_the_instant_and_before_the_history_are_the_samples_themselves():
    h = _arc_samples()
    assert pose_at(h, h[2][0]) == h[2][1:]
    assert pose_at(h, -5) == h[0][1:]
    assert pose_at(h[:1], 10**9) == h[0][1:]
