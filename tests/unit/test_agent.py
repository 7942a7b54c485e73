"""The agent's estimator and policy, without Zenoh."""

import math

import numpy as np
import pytest

from agents.estimator import Track, VisualEstimator
from agents.policy import decide
from fleet.config_io import parse_experiment
from fleet.control.measurements import relative
from fleet.sim import formation_omega
from fleet.wire.messages import agent_config_for
from fleet.sim import simulate
from tests.conftest import experiment


def circle(t, r=1.0, w=0.2, phase=0.0, c=(0.0, 0.0)):
    """A robot on a circle of radius r at angular rate w: position, heading, speed."""
    a = phase + w * t
    return np.array([c[0] + r * math.cos(a), c[1] + r * math.sin(a)]), a + math.pi / 2, r * w


def feed(est, ts, order=None, drop=()):
    """Own robot on one circle, neighbour 'j' on another, sampled at ts."""
    idx = list(range(len(ts))) if order is None else order
    for k in idx:
        if k in drop:
            continue
        t = ts[k]
        p, th, _ = circle(t)
        est.add_own(t, p[0], p[1], th)
        q, _, _ = circle(t, r=1.5, w=-0.1, phase=1.0, c=(0.5, 0.2))
        est.add_neighbour("j", t, q[0], q[1])


def exact_at(t):
    p, th, v = circle(t)
    q, thj, vj = circle(t, r=1.5, w=-0.1, phase=1.0, c=(0.5, 0.2))
    return relative(p, th, v, 0.2, q, abs(vj), thj + (math.pi if vj < 0 else 0.0))


@pytest.mark.parametrize("window", [0.2, 0.5])
def test_estimator_matches_analytic_measurements(window):
    ts = np.arange(0, 10, 0.05)
    est = VisualEstimator(["j"], window, 1.0)
    feed(est, ts)
    t = ts[-1]
    (m,), stale = est.measure(t, omega_self=0.2)
    ex = exact_at(t)
    assert not stale
    assert m.range == pytest.approx(float(ex.range), abs=1e-12)  # exact stamps: no estimate needed
    assert m.bearing == pytest.approx(float(ex.bearing), abs=1e-12)
    # derivatives from a quadratic fit: exact up to the third derivative of the motion, so
    # within 1e-3 rad/s, 1/s of the analytic values on these arcs
    assert m.flow == pytest.approx(float(ex.flow), abs=1e-3)
    assert m.loom == pytest.approx(float(ex.loom), abs=1e-3)


def test_estimator_is_unchanged_by_reordering_duplicates_and_ignores_arrival():
    ts = np.arange(0, 5, 0.05)
    a = VisualEstimator(["j"], 0.5, 1.0)
    feed(a, ts)
    b = VisualEstimator(["j"], 0.5, 1.0)
    rng = np.random.default_rng(0)
    order = list(rng.permutation(len(ts))) + list(rng.integers(0, len(ts), 30))  # shuffled + duplicates
    feed(b, ts, order=order)
    assert a.measure(ts[-1], 0.2) == b.measure(ts[-1], 0.2)
    assert b.counts["duplicate"] >= 60  # own + neighbour duplicates dropped


def test_estimator_with_dropped_samples_stays_close():
    ts = np.arange(0, 5, 0.05)
    est = VisualEstimator(["j"], 0.5, 1.0)
    rng = np.random.default_rng(1)
    drop = set(rng.choice(len(ts) - 1, size=len(ts) // 3, replace=False))  # a third lost (not the last)
    feed(est, ts, drop=drop)
    (m,), _ = est.measure(ts[-1], 0.2)
    ex = exact_at(ts[-1])
    assert m.flow == pytest.approx(float(ex.flow), abs=2e-3)
    assert m.loom == pytest.approx(float(ex.loom), abs=2e-3)


def test_stale_neighbour_drops_out():
    est = VisualEstimator(["j", "k"], 0.5, stale_s=0.5)
    for t in np.arange(0, 3, 0.05):
        est.add_own(t, 0, 0, 0)
        est.add_neighbour("j", t, 1.0, 0.0)
        if t < 1.0:
            est.add_neighbour("k", t, 0.0, 1.0)
    meas, stale = est.measure(2.95, 0.0)
    assert [m.rid for m in meas] == ["j"] and stale == ["k"]


def test_track_ignores_non_finite():
    tr = Track()
    assert not tr.add(0.0, float("nan"), 0.0)
    assert tr.fit(0.0, 1.0) is None


def _decisions_against_exact(law, window, tol, **over):
    exp = parse_experiment(experiment(duration_s=20, integrator="zoh", record={"truth_hz": 20.0},
                                      topology="ring", law=law, **over))
    res = simulate(exp)
    ids = exp.robots.id_list()
    cfg = agent_config_for(exp, "x", ids[0])
    cfg = cfg.model_copy(update={"derivative_window_s": window})
    est = VisualEstimator(cfg.neighbours, window, 1.0)
    adj = exp.graph().adjacency()
    worst = 0.0
    for k, t in enumerate(res.t):
        est.add_own(t, *res.xy[k, 0], res.theta[k, 0])
        for j in cfg.neighbours:
            est.add_neighbour(j, t, *res.xy[k, ids.index(j)])
        omega_prev = res.omega[k - 1, 0] if k else 0.0
        meas, _ = est.measure(t, omega_prev)
        d = decide(cfg, meas, omega_prev)
        exact = formation_omega(exp, adj, res.xy[k], res.theta[k], res.omega[k - 1] if k else np.zeros(5)).omega[0]
        if k > 20:  # after the estimator window has filled
            worst = max(worst, abs(d.omega - exact))
    assert worst < tol, worst


def test_agent_circular_decision_equals_law_on_exact_values():
    _decisions_against_exact({"name": "circular-vision", "kappa": 0.05, "omega0": 0.2}, 0.5, 1e-12,
                             avoidance={"enabled": True, "kappa_p": 0.05, "d0": 1.0})


def test_agent_parallel_decision_equals_law_within_estimator_lag():
    # flow and loom come from a 0.25 s quadratic fit of sampled positions
    _decisions_against_exact({"name": "parallel-vision", "kappa": -1.0}, 0.25, 0.005,
                             robots={"count": 5, "random": {"area": [-1, 1, -1, 1], "min_separation": 0.3,
                                                            "heading": [-1.4, 1.4]}})


def test_policy_never_returns_non_finite_motion():
    exp = parse_experiment(experiment(law={"name": "parallel-vision", "kappa": -1.0, "form": "printed"}))
    cfg = agent_config_for(exp, "x", "r1")
    from agents.estimator import Measurement

    d = decide(cfg, [Measurement("r2", 1.0, 0.0, 0.3, 0.1)], 0.0)  # 1 + kappa cos(0) = 0: singular
    assert d.singular and abs(d.omega) == cfg.omega_max
    d = decide(cfg, [Measurement("r2", float("inf"), 0.0, 0.3, float("nan"))], 0.0)
    assert math.isfinite(d.v) and math.isfinite(d.omega)
    cfg2 = agent_config_for(parse_experiment(experiment(avoidance={"enabled": True})), "x", "r1")
    d = decide(cfg2, [Measurement("r2", 0.0, 0.0, 0.0, 0.0)], 0.0)  # zero range: avoidance infinite
    assert d.safe and d.v == 0.0 and d.omega == 0.0


def test_bearing_only_measurement_skips_the_fits_and_gives_the_same_range_and_bearing():
    from agents.estimator import VisualEstimator

    rng = np.random.default_rng(4)
    est = VisualEstimator(["a", "b", "c"], 0.5, 1.0)
    for i in range(30):
        t = 0.05 * i
        est.add_own(t, 0.01 * i, 0.02 * i, 0.1 * i)
        for j in ("a", "b", "c"):
            if not (j == "c" and i == 29):  # c's sample of the last tick is missing: extrapolated
                est.add_neighbour(j, t, *rng.uniform(-2, 2, 2))
    full, stale_full = est.measure(0.05 * 29, 0.3)
    fast, stale_fast = est.measure(0.05 * 29, 0.3, rates=False)
    assert stale_full == stale_fast == []
    for a, b in zip(full, fast):
        assert (a.rid, a.range, a.bearing) == (b.rid, b.range, b.bearing)
        assert np.isfinite(a.flow) and np.isnan(b.flow) and np.isnan(b.loom)


def test_switching_tracks_are_created_on_sight_expire_unseen_and_give_rates_once_mature():
    est = VisualEstimator(["b", "c"], window_s=0.5, stale_s=0.5, switching=True)
    assert est.tracks == {}
    dt = 0.05
    for k in range(30):  # own robot at rest; b drives along +x at 0.2 m/s, seen from t = 0.5 s on
        t = k * dt
        est.add_own(t, 0.0, 0.0, 0.0)
        if t >= 0.5 - 1e-9:
            est.add_neighbour("b", t, 1.0 + 0.2 * t, 1.0)
        est.add_neighbour("z", t, 5.0, 5.0)  # not a candidate: never tracked
        meas, stale = est.measure(t, 0.0, rates=True, only=["b"] if t >= 0.5 - 1e-9 else [])
        assert stale == []
        if t >= 0.5 - 1e-9:
            (m,) = meas
            young = t - 0.5 < 0.25 - 1e-9  # half the window of samples
            assert math.isnan(m.flow) == young, t
    assert est.counts["tracks_created"] == 1 and "z" not in est.tracks
    assert est.counts["rates_immature"] == 5  # 0.50 .. 0.70 s
    r = np.array([1.0 + 0.2 * 1.45, 1.0])  # the loom of b at the end: (r . r') / l^2
    assert m.loom == pytest.approx(r @ [0.2, 0.0] / (r @ r), rel=1e-6)
    est.expire(1.45 + 0.51)
    assert est.tracks == {} and est.counts["tracks_expired"] == 1
