"""The steering safety filter and deadlock resolution: closed-form cases, minimal
intervention, the feasibility check, and a dense start the brake-only filter froze."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fleet.config_io import parse_experiment
from fleet.control.deadlocks import Deadlocks
from fleet.control.ring_fit import following_distance, ring_capacity, ring_radius, ring_untouched
from fleet.control.safety import Barrier, filter_all, filter_one
from fleet.errors import ConfigError
from tests.unit.test_safety import HZ, R, V, W, barrier, gaps, run


def _speeds(path):
    return np.linalg.norm(np.diff(path, axis=0), axis=-1) * HZ  # (steps, robots)


def test_two_robots_head_on_swerve_past_each_other_instead_of_stopping():
    bar = barrier(steer=True)
    locks = Deadlocks(2, bar.tau, 2.0)
    path = run(bar, [[-0.6, 0.0], [0.6, 0.0]], [0.0, math.pi], V, 0.0, 200, deadlocks=locks)
    assert locks.summary()["deadlocks"] == 0
    assert gaps(path).min() >= bar.distance - 1e-9  # never closer than the safe distance
    speed = _speeds(path)
    # the minimal filter acts only once the barrier binds, close in: each brakes and turns on the
    # spot (measured 1.3 s), then drives on; short of a deadlock (2 s standing)
    assert np.sum(speed < 0.1 * V, axis=0).max() < 2.0 * HZ, np.sum(speed < 0.1 * V, axis=0)
    assert np.all(speed[-40:] > 0.99 * V)
    # both turned right (the rotational rule), so they went by each other left side to left side
    assert path[-1, 0, 1] < -1.0 and path[-1, 1, 1] > 1.0
    # the brake-only filter stops the same pair for good (test_safety: a deadlock)
    frozen = run(barrier(steer=False), [[-0.6, 0.0], [0.6, 0.0]], [0.0, math.pi], V, 0.0, 200)
    assert np.all(_speeds(frozen)[-50:] < 1e-9)


def test_a_robot_boxed_in_on_three_sides_leaves_by_the_fourth():
    bar = barrier(steer=True)
    box = [[0.0, 0.0], [0.4, 0.0], [0.0, 0.4], [0.0, -0.4]]  # open to -x; the others parked
    locks = Deadlocks(4, bar.tau, bar.deadlock_s)
    path = run(bar, box, [0.0] * 4, np.array([V, 0, 0, 0]), 0.0, 400, filtered=np.array([1, 0, 0, 0], bool),
               deadlocks=locks)
    assert min(gaps(path, 0, k).min() for k in (1, 2, 3)) >= bar.distance - 1e-9
    assert path[-1, 0, 0] < -2.0 and abs(path[-1, 0, 1]) < 0.5  # out through the open side, and on
    s = locks.summary()
    assert s["deadlocks"] == 1 and 2.0 <= s["deadlock_longest_s"] < 10.0 and s["deadlocked_at_end"] == 0
    # without resolution it stands where it is
    stuck = run(barrier(steer=True), box, [0.0] * 4, np.array([V, 0, 0, 0]), 0.0, 400,
                filtered=np.array([1, 0, 0, 0], bool))
    assert np.linalg.norm(stuck[-1, 0]) < 0.1


def test_nothing_in_range_or_an_admissible_law_command_passes_bit_for_bit():
    bar = barrier(steer=True)
    f = filter_one(bar, 0.2, 0.3, (0.0, 0.0), 0.4, [[1.5, 0.0], [0.0, -2.0]], Deadlocks(1, bar.tau, 2.0))
    assert (f.v, f.omega, f.active) == (0.2, 0.3, False)
    f = filter_one(bar, 0.2, 0.0, (0.0, 0.0), math.pi, [[0.5, 0.0]])  # in range, heading away
    assert (f.v, f.omega, f.active, f.near) == (0.2, 0.0, False, 1)
    rng = np.random.default_rng(2)
    for _ in range(100):  # wherever the brake-only filter leaves the command alone, so does this one
        xy = rng.uniform(-1.5, 1.5, (6, 2))
        th, om = rng.uniform(-np.pi, np.pi, 6), rng.uniform(-W, W, 6)
        old, new = filter_all(barrier(steer=False), V, om, xy, th), filter_all(bar, V, om, xy, th)
        assert np.all(new.v[~old.active] == V) and np.all(new.omega[~old.active] == om[~old.active])
        assert np.all(np.abs(new.v) <= V) and np.all(np.abs(new.omega) <= W)


def test_a_robot_pressed_outward_against_a_circle_brakes_along_its_path_instead_of_turning_in():
    """Circling counter-clockwise on a 1.75 m circle about the origin, a robot 0.385 m inside it
    heads +x at the bottom, its law at omega0 (a straighter path than its lane: it drifts out
    to the circle), a robot on the circle just ahead-outside. The law's command is refused.
    Priced by the circle centre's velocity (orbit = v / omega0), the filter brakes along the
    law's path: its centre c = p + orbit n(theta) keeps moving as the law moves it, c' = (v -
    orbit omega) g. Priced by turn rate, a turn in (to the lane's curvature) at full speed was
    nearly free, and held such robots inside a full circle for good (dense20 never formed)."""
    orbit = 0.2 / 0.1143
    me, ahead = np.array([0.0, -1.36]), np.array([[0.15, -1.745]])
    circling = barrier(steer=True, margin=0.08, heading_error_deg=10.0)._replace(orbit=orbit)
    f = filter_one(circling, V, V / orbit, me, 0.0, ahead)
    assert f.active and f.v < V
    assert f.omega <= V / orbit * 1.01  # not turned in: at most the law's own turn rate
    drift = lambda v, om: v - orbit * om  # the centre's speed along the heading
    assert abs(drift(f.v, f.omega) - drift(V, V / orbit)) < 0.2 * (V - f.v) + 1e-3  # the path kept
    by_rate = filter_one(circling._replace(orbit=0.0), V, V / orbit, me, 0.0, ahead)
    assert by_rate.omega > 3 * V / orbit and by_rate.v >= f.v  # the old pricing: turn in hard, for 1 % of speed


def test_deadlocks_are_counted_from_standing_while_the_law_wants_to_move():
    locks = Deadlocks(2, 0.05, 2.0)
    for _ in range(39):  # 1.95 s standing: not yet
        locks.update([V, 0.0], [0.0, 0.0])
    assert locks.summary()["deadlocks"] == 0  # robot 2's law wants nothing: never a deadlock
    locks.update([V, 0.0], [0.0, 0.0])
    assert locks.active.tolist() == [True, False]
    for _ in range(20):  # one second at full speed ends it
        locks.update([V, 0.0], [V, 0.0])
    s = locks.summary()
    assert s["deadlocks"] == 1 and s["deadlocked_at_end"] == 0 and s["deadlock_longest_s"] == pytest.approx(3.0)


def _dense(seed, kind="none", **safety):
    """The issue's dense start: 30 in 3 x 3 m on a 2 m circle (which the filter cannot hold for
    30: a study of the jam, criterion none, unless kind says otherwise)."""
    return parse_experiment({
        "name": "dense30", "seed": seed, "duration_s": 60.0,
        "robots": {"count": 30, "speed": 0.2, "radius": 0.15, "random": {"area": [-1.5, 1.5, -1.5, 1.5],
                                                                        "min_separation": 0.31}},
        "topology": "complete", "law": {"name": "circular-vision", "kappa": 0.05, "omega0": 0.1},
        "safety": {"enabled": True, **safety}, "criterion": {"kind": kind}})


@pytest.mark.slow
def test_a_dense_start_of_30_froze_under_the_brake_only_filter_and_moves_under_the_steering_one():
    """Seed 101: 30 Scarabs in 3 x 3 m on a 2 m circle; the brake-only filter had 0 of
    30 moving from t = 30 s on."""
    from fleet.analysis.summary import evaluate
    from fleet.sim import simulate_batch

    old, new = simulate_batch([_dense(101, steer=False, resolve_deadlocks=False), _dense(101)])
    moving = [int(np.sum(np.abs(r.v[-1]) > 0.1 * V)) for r in (old, new)]
    assert moving[0] <= 3, moving
    assert moving[1] >= 25, moving
    for r in (old, new):
        assert evaluate(r.exp, r.t, r.xy, r.theta, r.contacts, r.v)["contacts"]["count"] == 0
    assert new.counts["deadlocks"] >= 0 and "deadlock_longest_s" in new.counts


@pytest.mark.slow
def test_dense20_forms_its_circle_under_the_steering_filter_without_a_contact():
    """configs/safety/dense20.yaml (20 Scarabs from a 2.5 x 2.5 m square onto a 1.75 m circle):
    robots pinned inside the circle turned in for ever when a turn was priced by its rate; priced
    by the circle centre's velocity they merge (seed 8: strict settling at 161 s; the bare law,
    its robots passing through each other, at 440-460 s on this circle)."""
    from pathlib import Path

    from fleet.analysis.summary import evaluate
    from fleet.config_io import load_experiment
    from fleet.sim import simulate

    base = load_experiment(Path(__file__).resolve().parents[2] / "configs" / "safety" / "dense20.yaml")
    r = simulate(base.model_copy(update={"seed": 8, "duration_s": 240.0}))
    summary = evaluate(r.exp, r.t, r.xy, r.theta, r.contacts, r.v)
    assert summary["contacts"]["count"] == 0
    assert summary["passed"] and summary["settling_time"] < 200.0, summary["settling_time"]
    assert np.all(np.abs(r.v[-1]) > 0.9 * V)  # all driving at the end


def test_a_circle_that_cannot_hold_the_bodies_is_a_config_error_with_the_numbers():
    circle = {**_dense(1).model_dump(mode="json"), "criterion": {"kind": "circle"}}
    with pytest.raises(ConfigError) as exc:
        parse_experiment({**circle, "law": {"name": "circular-vision", "kappa": 0.05, "omega0": 0.2}})
    msg = str(exc.value)
    assert "a 1.00 m circle" in msg and "holds at most 12 robots of radius 0.15 m under the safety filter" in msg
    assert "0.38 m apart at margin 0.08 m" in msg and "braked closer than 0.50 m at safety.gain 5" in msg
    assert "this experiment has 30" in msg and "at least 2.40 m" in msg
    # the issue's own experiment: 30 bodies fit on its 2 m circle 0.38 m apart (33 would), but the
    # filter brakes that circle's robots (each follows the next 0.42 m behind): refused too
    with pytest.raises(ConfigError, match="a 2.00 m circle .* holds at most 25 robots"):
        parse_experiment(circle)
    # a study of the jam (no circle asked for) runs
    parse_experiment({**circle, "law": {"name": "circular-vision", "kappa": 0.05, "omega0": 0.2},
                      "criterion": {"kind": "none"}})
    # and an arena too small for the circle
    with pytest.raises(ConfigError, match="cannot form in it"):
        parse_experiment({**circle, "law": {"name": "circular-vision", "kappa": 0.05, "omega0": 0.08},
                          "arena": {"area": [-2, 2, -2, 2]}})


def test_the_circle_a_config_may_ask_for_is_one_the_filter_leaves_untouched():
    """ring_capacity's circle passes the filter bit for bit; one robot more and every robot is
    braked (its circle would shrink: no formation); following_distance is where the brake-only
    interval starts to bind on a straight line, and the ring's chord at capacity clears it."""
    bar = Barrier.of(_dense(1))
    d_f = following_distance(bar, V)
    ahead = np.array([[d_f * 1.001, 0.0]])
    assert filter_one(bar._replace(steer=False), V, 0.0, [0.0, 0.0], 0.0, ahead).v == V
    assert filter_one(bar._replace(steer=False), V, 0.0, [0.0, 0.0], 0.0, ahead * 0.99).v < V
    for r in (1.0, 1.75, 2.5):
        n = ring_capacity(bar, r, V, 60)
        assert ring_untouched(bar, n, r, V) and not ring_untouched(bar, n + 1, r, V)
        assert 2 * r * math.sin(math.pi / n) >= d_f * 0.95
        phase = np.arange(n + 1) * 2 * math.pi / (n + 1)
        xy = r * np.stack([np.cos(phase), np.sin(phase)], axis=-1)
        f = filter_all(bar, V, V / r, xy, phase + math.pi / 2)
        assert np.all(f.v < V)  # every robot of the one-too-many circle braked
    assert ring_capacity(bar, 1.75, V, 60) >= 20 and ring_capacity(bar, 2.5, V, 60) >= 30
    r20 = ring_radius(bar, 20, V)
    assert ring_untouched(bar, 20, r20, V) and not ring_untouched(bar, 20, r20 - 0.002, V)


    assert R == 0.15
