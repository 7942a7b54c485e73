"""The tracker's core (pure): every robot's EKF, gating and re-acquisition, the commands it
holds and the watchdog, over one world (tracker_sim.worlds: the emulated plant and sensors, or
a lab's ROS 2 robots and mocap).

sim: one tick = 1/pose_hz of sim time, integrated by the world in physics_substeps exact arcs
with the latest command held (zero-order hold), saturated to the robot limits; a robot whose
newest command is older than watchdog_s stops. Deterministic for a seed: the world's one
numpy Generator, drawn in a fixed order. A live world (ros2): a tick sends the held commands
and ``observe`` brings the EKF to the wall clock's now from what the sensors reported.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fleet.config import Experiment, resolve
from tracker_sim import ekf
from tracker_sim.worlds import make_world


REACQUIRE_AFTER = 6  # gated fixes in a row that agree (0.2 s at 30 Hz); outliers 0.5 m off agree with nothing


@dataclass(frozen=True)
class Estimate:
    x: float
    y: float
    theta: float
    cov: tuple[float, ...]  # 3x3 row-major


class TrackerCore:
    def __init__(self, exp: Experiment, world=None, log=None):
        exp = resolve(exp)
        self.exp = exp
        self.ids = exp.robots.id_list()
        self.index = {rid: k for k, rid in enumerate(self.ids)}
        n = len(self.ids)
        self.v = np.zeros(n)  # applied (saturated) command
        self.omega = np.zeros(n)
        self.cmd_t = np.full(n, -math.inf)  # sim time the newest valid command was received
        self.t = 0.0
        self.tick = 0
        self.dt = 1.0 / exp.tracker.pose_hz
        self.counts = {"fixes": 0, "fixes_gated": 0, "watchdog_stops": 0, "commands": 0, "commands_rejected": 0,
                       "contacts": 0, "contact_stops": 0, "reacquired": 0}
        self.world = world if world is not None else make_world(exp, self.counts, log)
        w = self.world
        self.noisy = w.live or exp.noise.enabled  # a real world's poses are always estimates
        s0 = ekf.init((0.0, 0.0, 0.0), *w.fix_sigma)
        self.filter = ekf.BatchFilter(w.state, np.broadcast_to(s0.P, (n, 3, 3)), w.horizon_s)
        self._P_new, self._agree_m = w.P_new, w.agree_m
        self._R, self._Q = w.R, w.Q  # constant for the run
        # re-acquisition: a run of gated fixes that agree with each other says the estimate, not
        # the camera, is wrong (after a lost track or a slip); an outlier agrees with nothing
        self._gated_run = np.zeros(n, int)
        self._last_gated = np.full((n, 2), np.nan)
        self._stopped = np.zeros(n, bool)

    @property
    def state(self) -> np.ndarray:
        """The world's true poses (n, 3) as far as it knows them (docs/design.md, Worlds)."""
        return self.world.state

    @property
    def bodies(self):
        return self.world.bodies

    def set_command(self, rid: str, v: float, omega: float, t_received: float) -> bool:
        """Hold a new command for robot rid, received at sim time t_received (the tracker's own
        clock: the watchdog ages it from there, never from a stamp the sender chose)."""
        k = self.index.get(rid)
        if k is None or not (math.isfinite(v) and math.isfinite(omega) and math.isfinite(t_received)):
            self.counts["commands_rejected"] += 1
            return False
        lim = self.exp.robots
        self.v[k] = min(max(v, -lim.speed), lim.speed)  # |v| <= speed: the safety filter may reverse
        self.omega[k] = min(max(omega, -lim.omega_max), lim.omega_max)
        self.cmd_t[k] = t_received
        self.counts["commands"] += 1
        return True

    def _stale(self, cmd_t):
        """Commands received at cmd_t that the watchdog no longer takes, as of now."""
        return (self.t - cmd_t) > self.exp.tracker.watchdog_s + 1e-9

    def _watchdog(self) -> np.ndarray:
        """Robots whose command is too old (or absent) get v = omega = 0."""
        stale = self._stale(self.cmd_t)
        newly = stale & ~self._stopped & np.isfinite(self.cmd_t)
        self.counts["watchdog_stops"] += int(np.count_nonzero(newly))
        self._stopped = stale
        return stale

    def step(self) -> None:
        """Advance one tick of sim time (a live world: send the tick's commands; its clock is the wall's)."""
        if self.world.live:
            return self._step_live()
        subs = self.exp.tracker.physics_substeps
        h = self.dt / subs
        w = self.world
        w.begin_tick()
        for _ in range(subs):
            still = self._watchdog() | w.held()
            v = np.where(still, 0.0, self.v)
            om = np.where(still, 0.0, self.omega)
            w.move(v, om, self.t, h)
            self.t += h
            if self.noisy:
                self._sense(v, om, h)
        self.tick += 1
        self.t = self.tick * self.dt  # no drift from repeated addition

    def _step_live(self) -> None:
        """A live world: the held commands (zero where the watchdog or the world holds a robot)
        go out now and steer the robots until the next tick."""
        still = self._watchdog() | self.world.held()
        self.world.command(np.where(still, 0.0, self.v), np.where(still, 0.0, self.omega))
        self.tick += 1
        self.t = self.tick * self.dt

    def send_now(self, rid: str) -> None:
        """A live world: robot rid's held command to its base now (zero where held)."""
        k = self.index[rid]
        still = self._stale(self.cmd_t[k]) or self.world.held()[k]  # as of now, not of the last tick
        self.world.command_one(k, 0.0 if still else self.v[k], 0.0 if still else self.omega[k])

    def start_live(self) -> None:
        """A live world at tick 0: every track starts at the robot's newest fix."""
        self.newest_capture = np.full(len(self.ids), -math.inf)
        x0 = self.world.first_poses()
        self.filter = ekf.BatchFilter(x0, np.broadcast_to(self._P_new, (len(self.ids), 3, 3)),
                                      self.world.horizon_s)

    def observe(self) -> None:
        """A live world: bring every robot's EKF to the tracker's time from what arrived
        since the last tick, substep by substep with the newest odometry by then, each fix
        fused at its capture time (a fix within half a substep of the filter's time is fused
        there; an older one in place, re-predicting to now)."""
        w = self.world
        if not w.live:
            return
        odometry, fixes = w.observe(self.t)
        f = self.filter
        subs = self.exp.tracker.physics_substeps
        h = (self.t - f.t) / subs if self.t > f.t else 0.0
        pending = sorted(fixes, key=lambda fx: fx[0])
        i = 0
        for j in range(subs + 1):
            group: list = []  # fixes of one instant (a mocap frame: every body's), fused as one batch
            while i < len(pending) and (h == 0.0 or pending[i][0] <= f.t + h / 2 or j == subs):
                captured, k, z = pending[i]
                at = captured if captured < f.t - h / 2 else f.t
                if group and (at != group[0][0] or any(g[1] == k for g in group)):
                    self._fuse_batch(group)
                    group = []
                group.append((at, k, z))
                i += 1
            if group:
                self._fuse_batch(group)
            if j == subs or h == 0.0:
                break
            v, om = odometry(f.t + h)
            f.predict(v, om, h, self._Q)
        f.t = self.t  # the same instant, without the substeps' rounding

    def _fuse_batch(self, group: list) -> None:
        """Fixes [(t, robot, z)] of one instant and distinct robots, in one call of the filter
        (each robot's EKF is its own: the same result as one call a fix, a fifth of the cost at n = 5)."""
        captured = group[0][0]
        order = sorted(range(len(group)), key=lambda g: group[g][1])
        robots = np.array([group[g][1] for g in order])
        z = np.array([group[g][2] for g in order], float)
        accepted, _ = self.filter.fuse(robots, z, self._R, captured)
        took = robots[accepted]  # the newest capture each robot's estimate holds (the fix -> cmd_vel latency)
        self.newest_capture[took] = np.maximum(self.newest_capture[took], captured)
        self.counts["fixes"] += len(robots)
        self.counts["fixes_gated"] += len(robots) - int(np.count_nonzero(accepted))
        self._reacquire(captured, robots, z, accepted)

    def stopped(self) -> np.ndarray:
        """Robots held still: watchdog-stopped, or by the world (a contact, a lost sensor)."""
        return self._stopped | self.world.held()

    def _sense(self, v, om, h) -> None:
        """Odometry, camera frames and every robot's EKF, as arrays over robots."""
        odo, arrived = self.world.sense(v, om, self.t, h)
        self.filter.predict(*odo, h, self._Q)
        for captured, robots, z in arrived:
            accepted, _ = self.filter.fuse(robots, z, self._R, captured)
            self.counts["fixes"] += len(robots)
            self.counts["fixes_gated"] += len(robots) - int(np.count_nonzero(accepted))
            self._reacquire(captured, np.asarray(robots), np.asarray(z, float), accepted)

    def _reacquire(self, captured: float, robots, z, accepted) -> None:
        """Restart a robot's track from the camera after REACQUIRE_AFTER gated fixes in a row that
        agree with each other: the gate (99.9 %) keeps rejecting good fixes once an estimate has
        drifted on odometry, and would lock the robot out for tens of seconds."""
        self._gated_run[robots[accepted]] = 0
        for k, fix in zip(robots[~accepted], z[~accepted]):
            last = self._last_gated[k]
            agrees = self._gated_run[k] > 0 and math.hypot(fix[0] - last[0], fix[1] - last[1]) <= self._agree_m
            self._gated_run[k] = self._gated_run[k] + 1 if agrees else 1
            self._last_gated[k] = fix[:2]
            if self._gated_run[k] >= REACQUIRE_AFTER:
                self.filter.reset(int(k), fix, self._P_new, captured)
                self._gated_run[k] = 0
                self.counts["reacquired"] += 1

    def estimate(self, rid: str) -> Estimate:
        """The fused pose published to the robot (ground truth when noise is off)."""
        k = self.index[rid]
        if not self.noisy:
            x, y, th = self.state[k]
            return Estimate(float(x), float(y), float(th), (0.0,) * 9)
        x, P = self.filter.x[k], self.filter.P[k]
        return Estimate(float(x[0]), float(x[1]), float(x[2]), tuple(P.ravel().tolist()))

    def estimates(self) -> list[Estimate]:
        """estimate() of every robot in id order, in one pass over the arrays (the same floats:
        per robot, the tracker's tick spent ~4 us a robot on indexing and float())."""
        if not self.noisy:
            return [Estimate(x, y, th, (0.0,) * 9) for x, y, th in self.state.tolist()]
        covs = self.filter.P.reshape(len(self.ids), 9).tolist()
        return [Estimate(x, y, th, tuple(c)) for (x, y, th), c in zip(self.filter.x.tolist(), covs)]

    def truths(self) -> list[tuple[float, float, float, float, float]]:
        """truth() of every robot in id order, in one pass over the arrays."""
        still = (self._stopped | self.world.held()).tolist()
        return [(x, y, th, 0.0 if s else v, 0.0 if s else om)
                for (x, y, th), v, om, s in zip(self.state[:, :3].tolist(), self.v.tolist(), self.omega.tolist(), still)]

    def truth(self, rid: str) -> tuple[float, float, float, float, float]:
        """(x, y, theta, v, omega) actually executed over the last substep."""
        k = self.index[rid]
        stale = self._stopped[k] or self.world.held()[k]
        return (float(self.state[k, 0]), float(self.state[k, 1]), float(self.state[k, 2]),
                0.0 if stale else float(self.v[k]), 0.0 if stale else float(self.omega[k]))
