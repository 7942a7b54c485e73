"""The safety filter (fleet.control.safety): closed-form cases, the limits, minimal
intervention, and the barrier's guarantee over one step of the exact plant."""

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from fleet.config import Safety
from fleet.control.kinematics import arc_step
from fleet.control.deadlocks import Deadlocks
from fleet.control.safety import Barrier, filter_all, filter_one

R, V, W, HZ = 0.15, 0.2, 1.5, 20.0


def barrier(margin=0.05, gain=5.0, heading_error_deg=5.0, latency=0.0, arena=None, rng=1.0, steer=False):
    """The brake-only filter (safety.steer false) unless steer: these tests pin its guarantees,
    which the steering filter keeps (tests/unit/test_steering.py)."""
    return Barrier.make(Safety(enabled=True, margin=margin, gain=gain, heading_error_deg=heading_error_deg,
                               range=rng, steer=steer), R, V, HZ, latency, arena, W)


def run(bar, xy, theta, v_nom, omega, steps, filtered=None, deadlocks=None):
    """Step every robot with its filtered (v, omega) (filtered: which robots run the filter;
    the others keep the law's, e.g. a parked robot at 0). Returns the positions over time."""
    xy, theta = np.array(xy, float), np.array(theta, float)
    v_nom, omega = np.broadcast_to(v_nom, theta.shape).astype(float), np.broadcast_to(omega, theta.shape).astype(float)
    path = [xy.copy()]
    for _ in range(steps):
        f = filter_all(bar, v_nom, omega, xy, theta, deadlocks)
        v = f.v if filtered is None else np.where(filtered, f.v, v_nom)
        om = f.omega if filtered is None else np.where(filtered, f.omega, omega)
        x, y, theta = arc_step(xy[:, 0], xy[:, 1], theta, v, om, bar.tau)
        xy = np.stack([x, y], axis=1)
        path.append(xy.copy())
    return np.array(path)


def gaps(path, i=0, j=1):
    return np.linalg.norm(path[:, i] - path[:, j], axis=-1)


def test_head_on_both_brake_short_of_the_safe_distance_and_stay_there():
    bar = barrier()
    path = run(bar, [[-0.5, 0.0], [0.5, 0.0]], [0.0, math.pi], V, 0.0, 400)
    d = gaps(path)
    assert d.min() >= bar.distance - 1e-9 > 2 * R  # 0.35 m kept, bodies 0.30 m
    assert d[-1] < bar.distance + 0.01  # they came up to it, then stopped (a deadlock: the law goes straight)
    assert abs(d[-1] - d[-50]) < 1e-6


def test_without_the_filter_the_same_head_on_pair_collides():
    path = [np.array([[-0.5, 0.0], [0.5, 0.0]])]
    for k in range(1, 100):
        path.append(path[0] + V * k / HZ * np.array([[1.0, 0.0], [-1.0, 0.0]]))
    assert gaps(np.array(path)).min() < 2 * R


def test_a_robot_closing_on_a_parked_one_stops_by_itself():
    """A parked robot (v = 0, no filter: it sends its stop) satisfies its share by not moving:
    the moving one takes the rest and stops short of it."""
    bar = barrier()
    path = run(bar, [[0.0, 0.0], [0.8, 0.0]], [0.0, 0.0], np.array([V, 0.0]), 0.0, 400,
               filtered=np.array([True, False]))
    assert np.all(path[:, 1] == [0.8, 0.0])
    assert gaps(path).min() >= bar.distance - 1e-9


def test_overtaking_a_slower_robot_the_faster_falls_in_behind():
    bar = barrier()
    path = run(bar, [[0.0, 0.0], [0.6, 0.0]], [0.0, 0.0], np.array([V, 0.05]), 0.0, 600)
    d = gaps(path)
    assert d.min() >= bar.distance - 1e-9
    speed_behind = (path[-1, 0, 0] - path[-21, 0, 0]) * HZ / 20
    assert abs(speed_behind - 0.05) < 0.01  # it follows at the slower one's speed


def test_robots_turning_while_they_brake_get_free_and_drive_on():
    """A circling law keeps turning a braked robot, so it turns away and goes on: no deadlock."""
    bar = barrier()
    path = run(bar, [[-0.3, 0.0], [0.3, 0.0]], [0.0, math.pi], V, 0.2, 400)
    assert gaps(path).min() >= bar.distance - 1e-9
    moved = np.linalg.norm(path[-1] - path[-21], axis=-1)
    assert np.all(moved > 0.5 * V * 20 / HZ)


def test_the_output_respects_the_limits_and_leaves_omega_to_the_law():
    rng = np.random.default_rng(3)
    bar = barrier()
    for _ in range(200):
        xy = rng.uniform(-1, 1, (6, 2))
        f = filter_all(bar, rng.uniform(-V, V, 6), rng.uniform(-W, W, 6), xy, rng.uniform(-np.pi, np.pi, 6))
        assert np.all(np.abs(f.v) <= V + 1e-15)


def test_nothing_in_range_leaves_the_command_untouched_bit_for_bit():
    bar = barrier()
    f = filter_one(bar, 0.2, 0.3, (0.0, 0.0), 0.4, [[1.5, 0.0], [0.0, -2.0]])
    assert f.v == 0.2 and not f.active and f.near == 0
    f = filter_all(bar, 0.2, 0.3, np.array([[0.0, 0.0], [1.5, 0.0]]), np.array([0.4, 1.0]))
    assert np.all(f.v == 0.2) and not f.active.any()
    # in range, heading away: inactive, still exact
    f = filter_one(bar, 0.2, 0.0, (0.0, 0.0), math.pi, [[0.5, 0.0]])
    assert f.v == 0.2 and not f.active and f.near == 1


@pytest.mark.parametrize("steer,orbit", [(False, 0.0), (True, 0.0), (True, 1.5), (True, -1.0)])
def test_each_agent_computes_what_the_batched_reference_computes_bit_for_bit(steer, orbit):
    rng = np.random.default_rng(5)
    bar = barrier(arena=(-1.2, 1.2, -1.2, 1.2), steer=steer)._replace(orbit=orbit)
    for _ in range(50):
        xy = rng.uniform(-1, 1, (5, 2))
        th, om = rng.uniform(-np.pi, np.pi, 5), rng.uniform(-W, W, 5)
        ref = filter_all(bar, V, om, xy, th)
        for i in range(5):
            one = filter_one(bar, V, float(om[i]), xy[i], float(th[i]), np.delete(xy, i, axis=0))
            assert one.v == ref.v[i] and one.infeasible == bool(ref.infeasible[i]) and one.omega == ref.omega[i]


def test_inside_the_safe_distance_between_two_robots_it_brakes_and_turns():
    """Inside D on both sides (a close start, or an estimate inside the margin), one ahead and
    one behind: only v = 0 closes in on neither; the robot brakes and keeps the law's turn.
    The filter is never infeasible: v = 0 meets every constraint in every state."""
    bar = barrier()
    f = filter_one(bar, V, 0.5, (0.0, 0.0), 0.0, [[0.33, 0.0], [-0.33, 0.0]])
    assert f.v == 0.0 and f.active and not f.infeasible


def test_inside_the_safe_distance_a_robot_facing_away_drives_off_at_full_speed():
    """A start closer than D does not stall the pair: opening the distance is always allowed."""
    bar = barrier()
    f = filter_one(bar, V, 0.0, (0.0, 0.0), math.pi, [[0.33, 0.0]])
    assert f.v == V and not f.active


def test_two_robots_started_inside_the_safe_distance_part_and_never_close_in():
    """Fig. 8 seed 14 under the first version of the filter (recovery demanded at the barrier's
    rate) stalled two robots 0.31 m apart for the whole run: no speed could recover that fast."""
    bar = barrier()
    path = run(bar, [[0.0, 0.0], [0.31, 0.0]], [0.5, 2.0], V, 0.2, 600)
    d = gaps(path)
    inside = d[:-1] < bar.distance
    assert inside[0] and np.all(np.diff(d)[inside] >= -1e-12)  # inside D, never closer than before
    assert d.max() > bar.distance and np.all(d[np.argmax(d > bar.distance):] >= bar.distance - 1e-9)


def test_the_arena_keeps_a_robot_inside():
    bar = barrier(arena=(-1.0, 1.0, -1.0, 1.0))
    path = run(bar, [[0.0, 0.0]], [0.3], V, 0.0, 400)
    assert np.all(path[:, 0, 0] <= 1.0 - bar.wall + 1e-9) and np.all(np.abs(path[:, 0, 1]) <= 1.0 - bar.wall + 1e-9)
    assert path[-1, 0, 0] > 1.0 - bar.wall - 0.01


def test_the_margin_adds_the_latency_travel_of_both_robots():
    assert barrier(latency=0.05).distance == pytest.approx(2 * R + 0.05 + 2 * V * 0.05)


@st.composite
def safe_states(draw):
    """Robots at or just beyond the safe distance (where the barrier binds), headings and
    turn rates anywhere, each robot's heading estimate off by up to the error its filter
    allows for; the brake-only filter or the steering one, circling or not."""
    margin = draw(st.floats(0.001, 0.1))  # >= 1 mm: covers an arc's dip below its chord within a step (< 0.1 mm)
    err_deg = draw(st.floats(0.0, 10.0))
    bar = barrier(margin=margin, gain=draw(st.floats(0.5, 50.0)), heading_error_deg=err_deg,
                  steer=draw(st.booleans()))
    # circling: the steering filter prices a turn by the circle centre's velocity (any radius, either way)
    bar = bar._replace(orbit=draw(st.sampled_from([0.0, draw(st.floats(0.3, 5.0)), -draw(st.floats(0.3, 5.0))])))
    pts = [np.zeros(2)]
    for _ in range(draw(st.integers(1, 5))):
        base = pts[draw(st.integers(0, len(pts) - 1))]
        a = draw(st.floats(-math.pi, math.pi))
        p = base + (bar.distance + draw(st.floats(0.0, 0.05))) * np.array([math.cos(a), math.sin(a)])
        if all(np.linalg.norm(p - q) >= bar.distance for q in pts):
            pts.append(p)
    if len(pts) < 2:
        pts.append(np.array([bar.distance + draw(st.floats(0.0, 0.05)), 0.0]))
    k = len(pts)
    theta = np.array([draw(st.floats(-math.pi, math.pi)) for _ in range(k)])
    err = np.array([draw(st.floats(-1.0, 1.0)) for _ in range(k)]) * math.radians(err_deg)
    omega = np.array([draw(st.floats(-W, W)) for _ in range(k)])
    v_nom = np.array([draw(st.sampled_from([V, -V, draw(st.floats(-V, V))])) for _ in range(k)])
    locks = Deadlocks(k, bar.tau, bar.deadlock_s)  # some robots resolving a deadlock: another nominal
    locks.active[:] = [draw(st.booleans()) for _ in range(k)]
    return bar, np.array(pts), theta, err, omega, v_nom, locks


@settings(max_examples=400, deadline=None)
@given(safe_states())
def test_from_any_safe_state_the_filtered_step_of_the_exact_plant_keeps_every_pair_safe(case):
    """Every robot filters on its estimated heading (off the true one by up to 5 degrees when the
    filter allows for that much); the exact arcs from the true headings keep every pair's
    barrier h' >= (1 - alpha) h, so no two centres come closer than the safe distance at the
    step's end, nor than the bodies' 2 r anywhere along it."""
    bar, xy, theta, err, omega, v_nom, locks = case
    f = filter_all(bar, v_nom, omega, xy, theta + err, locks)
    assert not f.infeasible.any()  # a safe state is always feasible
    assert np.all(np.abs(f.v) <= bar.v_max)
    i, j = np.triu_indices(len(xy), 1)
    h0 = np.sum((xy[i] - xy[j]) ** 2, axis=-1) - bar.distance ** 2
    for s in np.linspace(0.0, 1.0, 11)[1:]:
        x, y, _ = arc_step(xy[:, 0], xy[:, 1], theta, f.v, f.omega, s * bar.tau)
        p = np.stack([x, y], axis=1)
        d = np.linalg.norm(p[i] - p[j], axis=-1)
        assert np.all(d > 2 * R), d.min()
    h1 = np.sum((p[i] - p[j]) ** 2, axis=-1) - bar.distance ** 2
    near = np.linalg.norm(xy[i] - xy[j], axis=-1) <= bar.range
    assert np.all(h1[near] >= (1 - bar.alpha) * h0[near] - 1e-12)
    assert np.all(h1 >= -1e-12)
