"""Plant, sensors and EKF of the tracker emulator, against closed forms and statistics."""

import math
from pathlib import Path

import numpy as np
import pytest

from fleet.config_io import parse_experiment
from fleet.control.kinematics import arc_step
from tests.conftest import experiment
from tracker_sim import ekf
from tracker_sim.core import TrackerCore
from tracker_sim.sensors import Cameras, Odometry, Slips


def test_arc_closed_form_full_circle_and_straight_line():
    x, y, th = arc_step(0.0, 0.0, 0.0, 0.2, 0.2, 2 * math.pi / 0.2)
    assert (float(x), float(y)) == pytest.approx((0.0, 0.0), abs=1e-12)
    x, y, th = arc_step(0.0, 0.0, 0.0, 0.2, 0.2, math.pi / 0.2)  # half circle of radius 1
    assert (float(x), float(y), float(th)) == pytest.approx((0.0, 2.0, math.pi), abs=1e-12)
    x, y, _ = arc_step(1.0, 1.0, math.pi / 2, 0.5, 0.0, 2.0)
    assert (float(x), float(y)) == pytest.approx((1.0, 2.0))


def test_arc_step_gives_every_robot_the_same_floats_whatever_the_others_do():
    """arc_step takes a shorter path when every robot turns (or none does); a robot's result
    must not depend on which path its fleet took: lockstep truth is byte-identical across it."""
    rng = np.random.default_rng(4)
    x, y, th, v = (rng.uniform(-3, 3, 40) for _ in range(4))
    om = rng.uniform(-1.5, 1.5, 40)
    om[::4] = 0.0  # a mixed fleet: the general path, both branches
    mixed = arc_step(x, y, th, v, om, 0.01)
    turning, straight = om != 0.0, om == 0.0
    arcs = arc_step(x[turning], y[turning], th[turning], v[turning], om[turning], 0.01)
    lines = arc_step(x[straight], y[straight], th[straight], v[straight], om[straight], 0.01)
    for m, a, s in zip(mixed, arcs, lines):
        assert m[turning].tobytes() == a.tobytes() and m[straight].tobytes() == s.tobytes()


def core(**over):
    return TrackerCore(parse_experiment(experiment(**over)))


def test_plant_applies_limits_and_zero_order_hold():
    c = core(noise={"enabled": False}, robots={"count": 2, "random": None, "poses": [{"x": 0, "y": 0, "theta": 0}, {"x": 5, "y": 0, "theta": 0}]})
    c.set_command("r1", 9.0, 9.0, 0.0)  # clipped to 0.2 m/s and 1.5 rad/s
    for _ in range(4):
        c.step()
    assert c.v[0] == 0.2 and c.omega[0] == 1.5
    x, y, th, v, om = c.truth("r1")
    ex, ey, eth = arc_step(0, 0, 0, 0.2, 1.5, 4 * c.dt)
    assert (x, y, th) == pytest.approx((float(ex), float(ey), float(eth)), abs=1e-12)
    assert c.truth("r2")[:3] == (5.0, 0.0, 0.0)  # no command: stands still


def test_watchdog_stops_a_robot_whose_command_is_old():
    c = core(noise={"enabled": False}, tracker={"watchdog_s": 0.5})
    c.set_command("r1", 0.2, 0.0, 0.0)
    while c.t < 0.45:
        c.step()
    assert c.truth("r1")[3] == 0.2
    before = c.truth("r1")[:2]
    for _ in range(10):
        c.step()
    after = c.truth("r1")[:2]
    assert c.counts["watchdog_stops"] == 1
    assert c.truth("r1")[3] == 0.0
    moved_after_stop = math.dist(before, after)
    assert moved_after_stop < 0.2 * 0.1  # at most the part of a tick before the timeout


def test_non_finite_or_unknown_commands_are_refused():
    c = core()
    assert not c.set_command("r1", float("nan"), 0.0, 0.0)
    assert not c.set_command("zz", 0.1, 0.0, 0.0)
    assert c.counts["commands_rejected"] == 2


def test_ekf_static_case_equals_closed_form_kalman_filter():
    # v = omega = 0: F = I and G Q G^T = 0, so the EKF is the static KF:
    # P_k = (P0^-1 + k R^-1)^-1 and x_k the information-weighted mean.
    rng = np.random.default_rng(1)
    P0 = np.diag([0.04, 0.09, 0.01])
    R = np.diag([0.01, 0.02, 0.005])
    s = ekf.EkfState(np.array([0.1, -0.2, 0.05]), P0.copy(), 0.0)
    zs = rng.normal(size=(8, 3)) * 0.05
    for z in zs:
        s = ekf.predict(s, 0.0, 0.0, 0.1, np.zeros((2, 2)), q_floor=0.0)  # the tracker's arrays, n = 1
        s = ekf.correct(s, z, R, gate=1e9).state
    info = np.linalg.inv(P0) + len(zs) * np.linalg.inv(R)
    P = np.linalg.inv(info)
    x = P @ (np.linalg.inv(P0) @ [0.1, -0.2, 0.05] + np.linalg.inv(R) @ zs.sum(axis=0))
    np.testing.assert_allclose(s.P, P, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(s.x, x, rtol=1e-9, atol=1e-12)


def test_ekf_wraps_the_heading_innovation():
    s = ekf.init([0, 0, math.pi - 0.01], 0.1, 0.1)
    c = ekf.correct(s, [0, 0, -math.pi + 0.01], np.diag([0.01, 0.01, 0.01]))
    assert c.accepted and abs(c.state.x[2]) > 3.1  # moved across +-pi, not through 0


def test_ekf_gates_an_outlier_and_refuses_nan():
    s = ekf.init([0, 0, 0], 0.02, 0.05)
    c = ekf.correct(s, [0.5, 0.0, 0.0], np.diag([0.02**2, 0.02**2, 0.09**2]))
    assert not c.accepted and c.mahalanobis2 > ekf.GATE_CHI2_3DOF and c.state is s
    with pytest.raises(ValueError):
        ekf.correct(s, [float("nan"), 0, 0], np.eye(3))
    with pytest.raises(ValueError):
        ekf.predict(s, float("inf"), 0, 0.1, np.eye(2))


def _run_filter(seed, steps=600, latency_s=0.0, robots=1):
    """Robots driving arcs, each with its own camera noise, in one filter (as the tracker runs
    them); returns per-step (errors (n, 3), P (n, 3, 3)) and the raw camera errors. With a
    latency, each fix arrives latency_s after its capture and the filter fuses it in place."""
    rng = np.random.default_rng(seed)
    n = robots
    cam = Cameras(n, 30.0, 0.02, math.radians(5), dropout=0.05, latency_s=latency_s)
    odo = Odometry(0.21, 0.01)
    truth = np.tile([0.0, 0.0, 0.3], (n, 1))
    h, t = 0.01, 0.0
    s0 = ekf.init((0.0, 0.0, 0.0), 0.02, math.radians(5))
    f = ekf.BatchFilter(truth + rng.normal(size=(n, 3)) * [0.02, 0.02, math.radians(5)],
                        np.broadcast_to(s0.P, (n, 3, 3)), latency_s + 2 * h)
    errs, raw = [], []
    for _ in range(steps):
        v, om = np.full(n, 0.2), np.full(n, 0.3 * math.sin(t))
        truth = np.stack(arc_step(truth[:, 0], truth[:, 1], truth[:, 2], v, om, h), axis=1)
        t += h
        f.predict(*odo.measure(v, om, rng), h, odo.input_cov())
        cam.sample(t, truth, rng)
        for captured, seen, z in cam.arrived(t):
            raw.extend(np.hypot(*(z[:, :2] - truth[seen, :2]).T))
            f.fuse(seen, z, cam.measurement_cov(), captured)
        e = f.x - truth
        e[:, 2] = np.remainder(e[:, 2] + math.pi, 2 * math.pi) - math.pi
        errs.append((e, f.P.copy()))
    return errs, raw


@pytest.mark.parametrize("latency_s", [0.0, 0.05, 0.1])
def test_ekf_is_consistent_nees_within_chi_square_bounds(latency_s):
    # NEES e^T P^-1 e at one instant over independent robots (errors at nearby instants of one
    # robot are strongly correlated, so they are not pooled): its mean over N robots is
    # chi-square(3N)/N for a consistent filter; 99 % two-sided bounds. Late fixes fused as if
    # current gave mean NEES 17-27 at 50 ms and 58-95 at 100 ms.
    runs = 150
    errs = _run_filter(0, steps=400, latency_s=latency_s, robots=runs)[0]
    half = 2.576 * math.sqrt(2 * 3 * runs)
    lo, hi = (3 * runs - half) / runs, (3 * runs + half) / runs
    for k in (199, 399):
        e, P = errs[k]
        nees = np.einsum("ki,ki->k", e, np.linalg.solve(P, e[:, :, None])[:, :, 0])
        assert lo < float(np.mean(nees)) < hi, (k, np.mean(nees))


def test_a_late_fix_fused_in_place_equals_the_same_fix_fused_in_time():
    # re-filtering is exact: predict, fix at t1, predict, predict == predict, predict, predict, late fix at t1
    q = np.diag([1e-4, 1e-3])
    z, R = np.array([0.03, -0.01, 0.02]), np.diag([4e-4, 4e-4, 7e-3])
    s0 = ekf.init([0, 0, 0], 0.02, 0.1)
    a, b = ekf.BatchFilter(s0.x, s0.P, 1.0), ekf.BatchFilter(s0.x, s0.P, 1.0)
    a.predict([0.2], [0.1], 0.01, q)
    a.fuse([0], z[None], R, a.t)
    for _ in range(2):
        a.predict([0.2], [0.1], 0.01, q)
    for _ in range(3):
        b.predict([0.2], [0.1], 0.01, q)
    b.fuse([0], z[None], R, 0.01)
    assert np.allclose(a.x, b.x, atol=1e-15) and np.allclose(a.P, b.P, atol=1e-15)


def test_fused_position_error_is_smaller_than_the_camera_error():
    errs, raw = _run_filter(7, steps=2000)
    fused = np.mean([np.hypot(*e[0, :2]) for e, _ in errs[200:]])
    assert fused < 0.7 * np.mean(raw)


def test_tracker_core_is_deterministic_for_a_seed():
    a, b = core(), core()
    for c in (a, b):
        for k, rid in enumerate(c.ids):
            c.set_command(rid, 0.2, 0.1 * k, 0.0)
        for _ in range(40):
            for rid in c.ids:
                c.set_command(rid, 0.2, 0.1, c.t)
            c.step()
    assert np.array_equal(a.state, b.state)
    assert a.estimate("r3") == b.estimate("r3")


def _fused_rms(seed=0, noise=None):
    """RMS fused error (cm, deg) of five robots driving arcs for 55 s."""
    from fleet.config_io import parse_experiment
    from tests.conftest import experiment

    e = parse_experiment(experiment(seed=seed, duration_s=60, noise=noise or {"enabled": True}))
    c = TrackerCore(e)
    ex, et = [], []
    for k in range(1200):
        for i, rid in enumerate(c.ids):
            c.set_command(rid, 0.2, 0.2 + 0.1 * math.sin(0.05 * k + i), c.t)
        c.step()
        if k > 100:
            for rid in c.ids:
                est, (x, y, th, _v, _w) = c.estimate(rid), c.truth(rid)
                ex.append(math.hypot(est.x - x, est.y - y))
                et.append(abs(math.remainder(est.theta - th, 2 * math.pi)))
    return 100 * math.sqrt(np.mean(np.square(ex))), math.degrees(math.sqrt(np.mean(np.square(et))))


WHITE = {"camera": {"bias_xy": 0.0, "bias_theta_deg": 0.0, "correlated_xy": 0.0, "correlated_theta_deg": 0.0,
                   "lost_rate_hz": 0.0}, "odometry": {"slip_rate_hz": 0.0}}


def test_the_default_tracker_has_a_real_trackers_fused_error():
    import yaml

    # white noise alone (the paper's stated sigma, as configs/paper/ runs it) is kind: ~0.35 cm, ~0.5 deg
    paper = yaml.safe_load((Path(__file__).resolve().parents[2] / "configs" / "paper" /
                            "fig08_circle_complete.yaml").read_text())["noise"]
    assert paper == WHITE
    white = _fused_rms(0, WHITE)
    assert white[0] < 0.6 and white[1] < 1.0, white
    # the default adds bias and correlated error the EKF cannot average away: a few cm and degrees
    for seed in range(3):
        cm, deg = _fused_rms(seed, {"enabled": True})
        assert 1.0 < cm < 4.0 and 1.0 < deg < 4.0, (seed, cm, deg)


def test_lost_tracks_last_a_second_or_more_and_slips_bend_the_odometry():
    rng = np.random.default_rng(3)
    cam = Cameras(1, 30.0, 0.0, 0.0, lost_rate_hz=0.5, lost_s=1.5)
    fixes, t = [], 0.0
    for _ in range(6000):  # 60 s at 100 Hz
        t += 0.01
        cam.sample(t, np.zeros((1, 3)), rng)
        fixes += [c for c, _robots, _z in cam.arrived(t)]
    gaps = np.diff(fixes)
    long = gaps[gaps > 0.1]
    assert len(long) >= 5 and np.all(long >= 1.0 - 1.5 / 30)  # each loss is >= 1 s of frames
    slips = Slips(2, rate_hz=100.0, length_s=0.5, fraction=0.3)
    factors = slips.step(0.0, 0.01, rng)
    assert np.any(factors != 1.0) and np.all((0.7 <= factors) & (factors <= 1.3))
    assert np.all(np.sum(factors != 1.0, axis=1) <= 1)  # one wheel of a robot slips, not both
    odo = Odometry(0.21, 0.0)
    v, w = odo.measure([0.2, 0.2], [0.0, 0.0], rng, factors)
    assert np.all(w[np.any(factors != 1.0, axis=1)] != 0.0)  # a slipping wheel reads as a turn that did not happen
    assert np.all(w[np.all(factors == 1.0, axis=1)] == 0.0)


def test_the_batched_predict_is_the_per_robot_predict():
    rng = np.random.default_rng(9)
    states = []
    for _ in range(7):
        a = rng.normal(size=(3, 3))
        states.append(ekf.EkfState(rng.normal(size=3), a @ a.T + np.eye(3) * 1e-3, 1.0))
    v, w = rng.uniform(0, 0.2, 7), rng.uniform(-1.5, 1.5, 7)
    w[2] = 0.0  # the straight-line branch too
    q = np.diag([1e-4, 2e-3])
    x, P = ekf.predict_arrays(np.array([s.x for s in states]), np.array([s.P for s in states]), v, w, 0.01, q)
    for k, s in enumerate(states):
        one = ekf.predict(s, v[k], w[k], 0.01, q)
        assert np.allclose(one.x, x[k], rtol=0, atol=1e-15) and np.allclose(one.P, P[k], rtol=0, atol=1e-15)
        assert one.t == s.t + 0.01


def test_a_filter_of_many_robots_is_each_robot_filtered_alone():
    """Arrays over robots change nothing: random subsets of robots get fixes in time, late (up to
    the horizon and beyond it) and gross (gated), and each robot's estimate equals a filter of
    that robot alone fed the same, to 1e-12."""
    rng = np.random.default_rng(5)
    n, h, q = 6, 0.01, np.diag([1e-4, 2e-3])
    R = np.diag([4e-4, 4e-4, 7e-3])
    x0 = rng.normal(size=(n, 3)) * 0.1
    P0 = np.broadcast_to(np.diag([4e-4, 4e-4, 7e-3]), (n, 3, 3))
    many = ekf.BatchFilter(x0, P0, 0.05)
    alone = [ekf.BatchFilter(x0[k], P0[k], 0.05) for k in range(n)]
    gated = 0
    for step in range(300):
        v, w = rng.uniform(0, 0.2, n), rng.uniform(-1.5, 1.5, n)
        many.predict(v, w, h, q)
        for k in range(n):
            alone[k].predict(v[k:k + 1], w[k:k + 1], h, q)
        for _ in range(rng.integers(0, 3)):
            robots = np.flatnonzero(rng.random(n) < 0.6)
            if not len(robots):
                continue
            captured = many.t - h * rng.integers(0, 8)  # in time, late, or older than the horizon
            z = many.x[robots] + rng.normal(size=(len(robots), 3)) * 0.02
            z[rng.random(len(robots)) < 0.1, :2] += 0.5  # an outlier now and then
            ok, _ = many.fuse(robots, z, R, captured)
            gated += int((~ok).sum())
            for i, k in enumerate(robots):
                ok_k, _ = alone[k].fuse([0], z[i:i + 1], R, captured)
                assert ok_k[0] == ok[i]
    assert gated > 10
    for k in range(n):
        np.testing.assert_allclose(many.x[k], alone[k].x[0], rtol=0, atol=1e-12)
        np.testing.assert_allclose(many.P[k], alone[k].P[0], rtol=0, atol=1e-12)


def _track_errors(seed: int, noise: dict, seconds: float = 300.0):
    """Five robots on slowly varying arcs (open loop) under the tracker: its worst position
    error (after warm-up), ticks over 10 cm, and its counts."""
    exp = parse_experiment(experiment(seed=seed, duration_s=seconds, robots={"count": 5}, noise=noise))
    c = TrackerCore(exp)
    worst, over = 0.0, 0
    for k in range(int(seconds * exp.tracker.pose_hz)):
        for i, rid in enumerate(c.ids):
            c.set_command(rid, 0.2, 0.2 + 0.1 * math.sin(0.05 * k + i), c.t)
        c.step()
        if k > 100:
            e = np.linalg.norm(c.filter.x[:, :2] - c.state[:, :2], axis=1)
            worst, over = max(worst, float(e.max())), over + int(np.sum(e > 0.1))
    return worst, over, c.counts


@pytest.mark.slow
def test_a_track_gone_wrong_is_reacquired_from_the_camera():
    """Seed 1 once lost robot r1's track at t ~ 135 s, and the 99.9 % gate then refused its
    good fixes for ~25 s (503 ticks over 10 cm, 46 cm at worst, before re-acquisition). A run of
    gated fixes that agree with each other restarts the track from the camera."""
    worst, over, counts = _track_errors(1, {"enabled": True})
    assert counts["reacquired"] >= 1
    assert over == 0 and worst < 0.1, (worst, over)


def test_outliers_are_still_gated_and_never_restart_a_track():
    """Gross outliers (10 %, 0.5 m off in any direction) agree with nothing: each is gated, none
    restarts a track, and the estimate stays within a few cm."""
    worst, over, counts = _track_errors(0, {"enabled": True, "camera": {"outlier": 0.1, "lost_rate_hz": 0.0},
                                            "odometry": {"slip_rate_hz": 0.0}}, seconds=60.0)
    assert counts["reacquired"] == 0
    assert counts["fixes_gated"] > 0.08 * counts["fixes"]
    assert worst < 0.08, worst


@pytest.mark.parametrize("noise", [True, False])
def test_estimates_and_truths_in_one_pass_are_the_per_robot_calls_bit_for_bit(noise):
    """The tick publishes from estimates()/truths() (one pass over the arrays): the very floats
    of estimate()/truth() robot by robot, a stopped robot's zero speed included."""
    core = TrackerCore(parse_experiment(experiment(noise={"enabled": noise})))
    for k, rid in enumerate(core.ids):
        if k != 2:  # r3 never commanded: the watchdog holds it
            core.set_command(rid, 0.1 + 0.02 * k, -0.3 + 0.1 * k, 0.0)
    for _ in range(7):
        core.step()
    one = [core.estimate(r) for r in core.ids], [core.truth(r) for r in core.ids]
    assert (core.estimates(), core.truths()) == one
    assert one[1][2][3:] == (0.0, 0.0) and one[1][0][3] != 0.0
    bits = lambda rows: [np.array(r, float).tobytes() for r in rows]  # noqa: E731 - -0.0 and 0.0 differ here
    assert bits(core.truths()) == bits(one[1]) and bits(e.cov for e in core.estimates()) == bits(e.cov for e in one[0])
