"""Bodies and contacts (fleet.control.bodies), in the tracker's plant and fleet sim."""

import math

import numpy as np
import pytest

from fleet.config_io import parse_experiment
from fleet.control.bodies import ARENA, Bodies, from_samples, segment_closest
from fleet.errors import ConfigError
from fleet.sim import simulate
from tests.conftest import experiment
from tracker_sim.core import TrackerCore

R = 0.15


def test_two_robots_passing_through_each_other_within_one_step_are_caught():
    """At the samples they are 1 m apart, before and after; in between their centres met."""
    p0, p1 = np.array([[-0.5, 0.0], [0.5, 0.0]]), np.array([[0.5, 0.0], [-0.5, 0.0]])
    b = Bodies(2, R, "pass", reach=2.0)
    b.near_pairs(p0)
    b.step(p0, p1, 0.0, 0.05)
    assert b.count == 1 and b.contacts[0].t == pytest.approx(0.05 * (1.0 - 0.3) / 2.0)
    assert from_samples([0.0, 0.05], [p0, p1], R, ["a", "b"])["count"] == 1  # the samples' reference too


def test_stop_puts_both_robots_where_they_touched_and_keeps_them_there():
    p0, p1 = np.array([[-0.5, 0.0], [0.5, 0.0]]), np.array([[0.5, 0.0], [-0.5, 0.0]])
    b = Bodies(2, R, "stop", reach=2.0)
    b.near_pairs(p0)
    q = b.step(p0, p1, 0.0, 1.0)
    assert np.linalg.norm(q[0] - q[1]) == pytest.approx(2 * R, abs=1e-12)
    assert b.crashed.all() and b.count == 1
    assert np.array_equal(b.step(q, q + 1.0, 1.0, 2.0), q)  # they stay
    assert b.count == 1


def test_pass_counts_each_time_a_pair_comes_into_contact():
    b = Bodies(2, R, "pass", reach=1.0)
    xs = [0.5, 0.2, 0.5, 0.5, 0.2, 0.5]  # in, out (a whole step apart), in again
    for a, c in zip(xs, xs[1:]):
        p0, p1 = np.array([[0.0, 0.0], [a, 0.0]]), np.array([[0.0, 0.0], [c, 0.0]])
        b.near_pairs(p0)
        b.step(p0, p1, 0.0, 1.0)
    assert b.count == 2


def test_a_robot_crossing_the_arena_edge_is_a_contact_and_stops_at_it():
    b = Bodies(1, R, "stop", arena=(-1.0, 1.0, -1.0, 1.0))
    q = b.step(np.array([[0.8, 0.0]]), np.array([[0.9, 0.0]]), 0.0, 1.0)
    assert b.count == 1 and b.contacts[0].b == ARENA
    assert q[0, 0] == pytest.approx(1.0 - R)


def test_segment_closest_is_exact():
    d2, s = segment_closest(np.array([-1.0, 0.3]), np.array([1.0, 0.3]))
    assert d2 == pytest.approx(0.09) and s == pytest.approx(0.5)


def test_the_tracker_stops_two_robots_at_their_touch_and_reports_it():
    exp = parse_experiment(experiment(robots={"count": 2, "radius": R, "random": None, "poses": [
        {"x": -0.5, "y": 0.0, "theta": 0.0}, {"x": 0.5, "y": 0.0, "theta": math.pi}]}, noise={"enabled": False}))
    core = TrackerCore(exp)
    for _ in range(100):
        for rid in core.ids:
            core.set_command(rid, 0.2, 0.0, core.t)
        core.step()
    assert core.counts["contacts"] == 1
    c = core.bodies.contacts[0]
    assert c.t == pytest.approx((1.0 - 2 * R) / 0.4, abs=1e-9)  # both at 0.2 m/s: 0.7 m closed at 0.4 m/s
    assert np.linalg.norm(core.state[0, :2] - core.state[1, :2]) == pytest.approx(2 * R, abs=1e-9)
    assert core.truth("r1")[3] == 0.0 and core.truth("r2")[3] == 0.0  # stopped, as a crash


def test_fleet_sim_counts_the_same_contact_the_tracker_does():
    exp = parse_experiment(experiment(duration_s=5.0, integrator="zoh", robots={"count": 2, "radius": R, "random": None, "poses": [
        {"x": -0.5, "y": 0.0, "theta": 0.0}, {"x": 0.5, "y": 0.0, "theta": math.pi}]},
        law={"name": "circular-vision", "kappa": 1e-9, "omega0": 1e-9}))
    r = simulate(exp)
    assert r.contacts["count"] == 1 and r.contacts["first_t"] == pytest.approx(1.75, abs=1e-9)
    assert r.contacts["pairs"][0][:2] == ["r1", "r2"] and r.contacts["stopped_robots"] == 2


def test_a_contact_fails_the_summary_unless_allowed():
    from fleet.analysis.summary import evaluate

    over = dict(duration_s=5.0, robots={"count": 2, "radius": R, "random": None, "poses": [
        {"x": -0.5, "y": 0.0, "theta": 0.0}, {"x": 0.5, "y": 0.0, "theta": math.pi}]},
        law={"name": "circular-vision", "kappa": 1e-9, "omega0": 1e-9}, criterion={"kind": "none"})
    for allow in (False, True):
        exp = parse_experiment(experiment(**{**over, "criterion": {"kind": "none", "allow_contact": allow}}))
        r = simulate(exp)
        s = evaluate(r.exp, r.t, r.xy, r.theta, r.contacts, r.v)
        assert s["formation_passed"] and s["passed"] is allow
        assert (s["contact_failure"] is None) is allow


def test_bodies_that_overlap_at_the_start_are_a_config_error():
    with pytest.raises(ConfigError, match="r1 and r2 start 0.200 m apart"):
        parse_experiment(experiment(robots={"count": 2, "radius": R, "random": None, "poses": [
            {"x": 0.0, "y": 0.0, "theta": 0.0}, {"x": 0.2, "y": 0.0, "theta": 0.0}]}))
    with pytest.raises(ConfigError, match="min_separation 0.2 m is less than 2 x radius"):
        parse_experiment(experiment(robots={"count": 2, "radius": R, "random": {"min_separation": 0.2}}))


def test_a_robot_outside_the_arena_at_the_start_is_a_config_error():
    with pytest.raises(ConfigError, match="r2 starts at"):
        parse_experiment(experiment(arena={"area": [-1, 1, -1, 1]}, robots={"count": 2, "radius": R, "random": None, "poses": [
            {"x": 0.0, "y": 0.0, "theta": 0.0}, {"x": 0.9, "y": 0.0, "theta": 0.0}]}))


def test_fleet_analyze_of_a_sim_recording_reports_the_contacts_fleet_sim_counted(tmp_path):
    """The file carries fleet sim's own record (judged on every step), not a re-judging of its
    10 Hz samples: the same count, pairs and first time."""
    from fleet.analysis.recording import write_sim_result
    from fleet.analysis.report import analyze

    exp = parse_experiment(experiment(duration_s=5.0, criterion={"kind": "none"}, robots={
        "count": 2, "radius": R, "random": None, "poses": [
            {"x": -0.5, "y": 0.0, "theta": 0.0}, {"x": 0.5, "y": 0.0, "theta": math.pi}]},
        law={"name": "circular-vision", "kappa": 1e-9, "omega0": 1e-9}))
    r = simulate(exp)
    s = analyze(write_sim_result(r, tmp_path / "s.mcap"))
    assert s["contacts"] == r.contacts and s["contacts"]["first_t"] == pytest.approx(1.75, abs=1e-9)
    assert s["passed"] is False and s["verdict"] == "failed"
