"""The tracker's core over a live world (what tracker_sim.worlds.ros2 does each tick), on a
scripted world of pure numbers: a unit test of the core's logic, not of ROS (tests/ros2 is)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fleet.config_io import parse_experiment
from fleet.control.bodies import Bodies
from fleet.control.kinematics import arc_step
from tracker_sim.core import TrackerCore

V, W = 0.2, 0.2
LATENCY = 0.03  # a fix arrives 30 ms after its capture: some arrive a tick late


class ScriptedWorld:
    """n robots on exact circles (robot k started at (k, 0)); perfect odometry at 50 Hz and
    fixes at 30 Hz (each frame a fix of every robot, captured at one instant, with noise when
    a generator is given), each delivered LATENCY after its capture."""

    live = True
    truth_source = "scripted"

    def __init__(self, n: int = 1, rng=None):
        self.n, self.rng = n, rng
        self.state = np.zeros((n, 3))
        self.bodies = Bodies(n, 0.0, "pass", None, reach=0.1)
        self.fix_sigma = (0.002, math.radians(0.5))
        self.R = np.diag([0.002 ** 2, 0.002 ** 2, math.radians(0.5) ** 2])
        self.Q = np.diag([1e-4, 1e-4])
        self.P_new, self.agree_m, self.horizon_s = 4 * self.R, 0.05, 0.5
        self.sent: list[tuple[float, float]] = []
        self.now = 0.0

    def pose(self, t, k: int = 0):
        x, y, th = arc_step(np.full(1, float(k)), np.zeros(1), np.zeros(1), np.full(1, V), np.full(1, W), t)
        return float(x[0]), float(y[0]), float(th[0])

    def held(self):
        return np.zeros(self.n, bool)

    def first_poses(self):
        return np.array([self.pose(0.0, k) for k in range(self.n)])

    def command(self, v, om):
        self.sent.append((float(v[0]), float(om[0])))

    def command_one(self, k, v, om):
        self.sent.append((v, om))

    def observe(self, t_now):
        t_prev, self.now = self.now, t_now
        self.state[0] = self.pose(t_now)
        odo = [(k / 50, V, W) for k in range(int(t_prev * 50), int(t_now * 50) + 1)]
        fixes = [(c, k, self._fix(c, k)) for c in (j / 30 for j in range(int(t_prev * 30), int(t_now * 30) + 2))
                 if t_prev < c + LATENCY <= t_now for k in range(self.n)]

        def at(t):
            return np.full(self.n, V), np.full(self.n, W)  # the newest twist by t: constant here
        assert odo
        return at, fixes

    def _fix(self, c, k):
        z = np.array(self.pose(c, k))
        if self.rng is not None:
            z += self.rng.normal(0.0, [0.002, 0.002, math.radians(0.5)])
        return tuple(z)


def core(n: int = 1, rng=None):
    exp = parse_experiment({"name": "live", "robots": {"count": n, "radius": 0.0},
                            "law": {"name": "circular-vision", "kappa": 0.05, "omega0": 0.2},
                            "clock": {"mode": "realtime"}})
    world = ScriptedWorld(n, rng)
    return TrackerCore(exp, world=world), world


def test_the_live_core_tracks_a_robot_from_late_fixes_and_odometry():
    c, w = core()
    c.start_live()
    for _ in range(200):  # 10 s
        c.observe()
        c.set_command("r1", V, W, c.t)
        c.step()
    c.observe()
    est = c.estimate("r1")
    x, y, th = w.pose(c.t)
    assert math.hypot(est.x - x, est.y - y) < 2e-3
    assert abs(math.remainder(est.theta - th, 2 * math.pi)) < math.radians(0.5)
    assert c.counts["fixes"] > 250 and c.counts["fixes_gated"] == 0
    assert c.newest_capture[0] > c.t - 0.1  # the estimate holds a fix from the last 100 ms


def test_a_frame_of_fixes_fused_as_one_batch_equals_them_fused_one_by_one(monkeypatch):
    """The live core fuses each mocap frame (every body, one capture instant) in one call of the
    filter; each robot's EKF is its own, so that is bit for bit the fusion one fix at a time."""
    def run(split: bool):
        c, _w = core(4, np.random.default_rng(7))
        calls = []
        batch = c._fuse_batch
        if split:
            c._fuse_batch = lambda group: [batch([g]) for g in group]
        else:
            c._fuse_batch = lambda group: (calls.append(len(group)), batch(group))
        c.start_live()
        for _ in range(100):
            c.observe()
            for rid in c.ids:
                c.set_command(rid, V, W, c.t)
            c.step()
        return c.filter.x.copy(), c.filter.P.copy(), c.newest_capture.copy(), dict(c.counts), calls
    x1, P1, cap1, n1, _ = run(split=True)
    x2, P2, cap2, n2, calls = run(split=False)
    assert max(calls) == 4 and len(calls) < 0.3 * n2["fixes"]  # batched: a call a frame, not a fix
    assert np.array_equal(x1, x2) and np.array_equal(P1, P2) and np.array_equal(cap1, cap2)
    assert n1 == n2 and n2["fixes"] > 4 * 140


def test_live_ticks_send_the_held_command_then_zero_at_the_watchdog():
    c, w = core()
    c.start_live()
    c.set_command("r1", 0.15, -0.3, c.t)
    c.step()
    assert w.sent[-1] == (0.15, -0.3)
    watchdog = c.exp.tracker.watchdog_s
    for _ in range(int(watchdog / c.dt) + 2):  # no new command: the watchdog holds the robot at zero
        c.observe()
        c.step()
    assert w.sent[-1] == (0.0, 0.0) and c.counts["watchdog_stops"] == 1
    c.set_command("r1", 0.1, 0.0, c.t)
    c.send_now("r1")  # an answer goes out as it arrives
    assert w.sent[-1] == (0.1, 0.0)


def test_lockstep_with_a_ros2_world_is_a_config_error():
    from fleet.errors import ConfigError

    with pytest.raises(ConfigError, match="set clock.mode realtime"):
        parse_experiment({"name": "x", "robots": {"count": 1},
                          "law": {"name": "circular-vision", "kappa": 0.05, "omega0": 0.2},
                          "world": {"kind": "ros2"}})
