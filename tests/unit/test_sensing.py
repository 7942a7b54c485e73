"""Sensing graphs (fleet.control.sensing): field of view, range, occlusion, direction."""

import math

import numpy as np
import pytest

from fleet.config_io import parse_experiment
from fleet.control.sensing import edge_list, seen_by, switches, visible
from fleet.errors import ConfigError

DEG = math.pi / 180


def test_the_field_of_view_is_centred_on_the_heading_and_directed():
    # robot 0 at the origin heading +x; robot 1 ahead heading +x (it looks away from 0)
    xy = np.array([[0.0, 0.0], [1.0, 0.0]])
    theta = np.array([0.0, 0.0])
    a = visible(xy, theta, fov=120 * DEG)
    assert a[0, 1] == 1 and a[1, 0] == 0  # 0 sees 1 ahead; 1 does not see 0 behind it
    assert visible(xy, theta)[1, 0] == 1  # all around: both see each other
    # the edge of the cone: bearing 59 deg is in a 120-degree view, 61 deg is not
    for b, inside in ((59, True), (61, False), (-59, True), (-61, False)):
        p = np.array([[0.0, 0.0], [math.cos(b * DEG), math.sin(b * DEG)]])
        assert bool(visible(p, theta, fov=120 * DEG)[0, 1]) is inside, b


def test_range_includes_its_bound_and_nothing_beyond():
    xy = np.array([[0.0, 0.0], [1.0, 0.0], [1.5, 0.0]])
    a = visible(xy, np.zeros(3), sense_range=1.0)
    assert edge_list(a) == [(0, 1), (1, 0), (1, 2), (2, 1)]


def test_a_nearer_robot_hides_the_one_behind_it_within_its_angular_width():
    xy = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.05], [2.0, 0.5]])
    a = visible(xy, np.zeros(4), body_radius=0.1)
    assert a[0, 1] == 1 and a[0, 2] == 0  # 2 is behind 1 (within asin(0.1 / 1) = 5.7 deg)
    assert a[0, 3] == 1  # 3 is 14 deg off: seen
    assert a[2, 0] == 0 and a[1, 0] == 1  # from 2, robot 1 hides 0; 1 sees 0 directly
    assert visible(xy, np.zeros(4))[0, 2] == 1  # occlusion off: seen


def test_no_limits_is_the_complete_graph_and_a_batch_is_each_alone():
    rng = np.random.default_rng(3)
    xy = rng.uniform(-2, 2, (4, 6, 2))
    th = rng.uniform(-math.pi, math.pi, (4, 6))
    assert np.array_equal(visible(xy[0], th[0]), 1 - np.eye(6))
    fov = np.array([60, 120, 200, 360]).reshape(-1, 1, 1) * DEG
    rng_m = np.array([0.5, 1.0, 2.0, np.inf]).reshape(-1, 1, 1)
    batch = visible(xy, th, rng_m, fov, 0.1)
    for b in range(4):
        assert np.array_equal(batch[b], visible(xy[b], th[b], rng_m[b, 0, 0], fov[b, 0, 0], 0.1))
    assert switches(batch[0], batch[3]) == int(np.sum(batch[0] != batch[3]))


def test_seen_by_stays_within_the_topology():
    from fleet.control.graph import make_graph

    from fleet.config import Sensing

    ring = make_graph("ring", 5).adjacency()
    xy = np.random.default_rng(0).uniform(-1, 1, (5, 2))
    th = np.zeros(5)
    assert np.array_equal(seen_by(Sensing(), ring, xy, th), ring)  # no limits: the topology
    assert np.array_equal(seen_by(None, ring, xy, th), ring)
    near = seen_by(Sensing(range=1.0), ring, xy, th)
    assert np.all(near <= ring) and np.array_equal(near, ring * visible(xy, th, 1.0))


BASE = {"name": "s", "robots": {"count": 3}, "law": {"name": "circular-vision", "kappa": 0.1, "omega0": 0.2}}


def test_sensing_config_sends_views_and_refuses_the_keys_transport():
    exp = parse_experiment({**BASE, "sensing": {"fov_deg": 120, "range": 1.5}}, "x.yaml")
    assert exp.transport() == "view" and exp.sensing.fov() == pytest.approx(120 * DEG)
    assert parse_experiment(BASE, "x.yaml").transport() == "keys"
    with pytest.raises(ConfigError, match="x.yaml.*sensing needs tracker.transport"):
        parse_experiment({**BASE, "sensing": {"fov_deg": 90}, "tracker": {"transport": "keys"}}, "x.yaml")
    with pytest.raises(ConfigError, match="sensing.fov_deg"):
        parse_experiment({**BASE, "sensing": {"fov_deg": 400}}, "x.yaml")
    with pytest.raises(ConfigError, match="sensing.rang"):
        parse_experiment({**BASE, "sensing": {"rang": 1.0}}, "x.yaml")
