"""The steering safety filter and deadlock resolution (issue 33): closed-form cases, minimal
intervention, the feasibility check, and a dense start the brake-only filter froze."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fleet.config_io import parse_experiment
from fleet.control.deadlocks import Deadlocks
from fleet.control.safety import filter_all, filter_one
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


def _dense(seed, **safety):
    return parse_experiment({
        "name": "dense30", "seed": seed, "duration_s": 60.0,
        "robots": {"count": 30, "speed": 0.2, "radius": 0.15, "random": {"area": [-1.5, 1.5, -1.5, 1.5],
                                                                        "min_separation": 0.31}},
        "topology": "complete", "law": {"name": "circular-vision", "kappa": 0.05, "omega0": 0.1},
        "safety": {"enabled": True, **safety}, "criterion": {"kind": "circle"}})


@pytest.mark.slow
def test_the_issues_dense_start_froze_under_the_brake_only_filter_and_moves_under_the_steering_one():
    """Issue 33, seed 101: 30 Scarabs in 3 x 3 m on a 2 m circle; the brake-only filter had 0 of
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


def test_a_circle_that_cannot_hold_the_bodies_is_a_config_error_with_the_numbers():
    with pytest.raises(ConfigError) as exc:
        parse_experiment({**_dense(1).model_dump(mode="json"),
                          "law": {"name": "circular-vision", "kappa": 0.05, "omega0": 0.2}})
    msg = str(exc.value)
    assert "a 1.00 m circle" in msg and "holds at most 16 robots of radius 0.15 m at margin 0.08 m" in msg
    assert "this experiment has 30" in msg and "at least 1.82 m" in msg
    # a study of the jam (no circle asked for) runs
    parse_experiment({**_dense(1).model_dump(mode="json"), "law": {"name": "circular-vision", "kappa": 0.05,
                                                                   "omega0": 0.2}, "criterion": {"kind": "none"}})
    # and an arena too small for the circle
    with pytest.raises(ConfigError, match="cannot form in it"):
        parse_experiment({**_dense(1).model_dump(mode="json"), "arena": {"area": [-2, 2, -2, 2]}})
    assert R == 0.15
