"""The tracker emulator's core: every robot's plant, camera, odometry and EKF (pure).

One tick = 1/pose_hz of sim time, integrated in physics_substeps exact arcs with the latest
command held (zero-order hold), saturated to the robot limits; a robot whose newest command
is older than watchdog_s stops. Deterministic for a seed: the only randomness is one
numpy Generator, drawn in a fixed order.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fleet.config import Experiment, resolve
from fleet.control.bodies import Bodies
from fleet.control.kinematics import arc_step
from tracker_sim import ekf
from tracker_sim.sensors import Cameras, Odometry, Slips


REACQUIRE_AFTER = 6  # gated fixes in a row that agree (0.2 s at 30 Hz); outliers 0.5 m off agree with nothing


@dataclass(frozen=True)
class Estimate:
    x: float
    y: float
    theta: float
    cov: tuple[float, ...]  # 3x3 row-major


class TrackerCore:
    def __init__(self, exp: Experiment):
        exp = resolve(exp)
        self.exp = exp
        self.ids = exp.robots.id_list()
        self.index = {rid: k for k, rid in enumerate(self.ids)}
        n = len(self.ids)
        poses = exp.robots.poses
        self.state = np.array([[p.x, p.y, p.theta] for p in poses], float)
        self.v = np.zeros(n)  # applied (saturated) command
        self.omega = np.zeros(n)
        self.cmd_t = np.full(n, -math.inf)  # sim time the newest valid command was received
        self.t = 0.0
        self.tick = 0
        self.dt = 1.0 / exp.tracker.pose_hz
        self.rng = np.random.default_rng([exp.seed, 0x7EAC])
        noise = exp.noise
        cam = noise.camera
        self.noisy = noise.enabled
        # each robot's constant tracker bias, drawn once from its own stream (seeded)
        brng = np.random.default_rng([exp.seed, 0xB1A5])
        bias = brng.normal(size=(n, 3)) * [cam.bias_xy, cam.bias_xy, math.radians(cam.bias_theta_deg)]
        self.cameras = Cameras(n, cam.rate_hz, cam.sigma_xy, math.radians(cam.sigma_theta_deg), cam.dropout,
                               cam.outlier, cam.latency_s, bias=bias, corr_xy=cam.correlated_xy,
                               corr_theta=math.radians(cam.correlated_theta_deg), corr_s=cam.correlation_s,
                               lost_rate_hz=cam.lost_rate_hz, lost_s=cam.lost_s)
        odo = noise.odometry
        self.odometry = Odometry(odo.wheel_base, odo.sigma_wheel)
        self.slips = Slips(n, odo.slip_rate_hz, odo.slip_s, odo.slip_fraction)
        # fixes come latency_s late: the filter keeps that much history to fuse them in place
        horizon = cam.latency_s + 2.0 * self.dt / exp.tracker.physics_substeps
        s0 = ekf.init((0.0, 0.0, 0.0), cam.sigma_xy, math.radians(cam.sigma_theta_deg))
        self.filter = ekf.BatchFilter(self.state, np.broadcast_to(s0.P, (n, 3, 3)), horizon)
        # a new track starts with the camera's own uncertainty, its bias and correlated error included
        self._P_new = np.diag([cam.sigma_xy ** 2 + cam.bias_xy ** 2 + cam.correlated_xy ** 2] * 2
                              + [math.radians(cam.sigma_theta_deg) ** 2 + math.radians(cam.bias_theta_deg) ** 2
                                 + math.radians(cam.correlated_theta_deg) ** 2])
        # consecutive fixes of one robot agree within this: white noise of two fixes (4 sigma), the
        # correlated error's change and the motion between frames
        self._agree_m = 4 * math.sqrt(2) * cam.sigma_xy + cam.correlated_xy + 2 * exp.robots.speed / cam.rate_hz
        self._R, self._Q = self.cameras.measurement_cov(), self.odometry.input_cov()  # constant for the run
        self.counts = {"fixes": 0, "fixes_gated": 0, "watchdog_stops": 0, "commands": 0, "commands_rejected": 0,
                       "contacts": 0, "contact_stops": 0, "reacquired": 0}
        # re-acquisition: a run of gated fixes that agree with each other says the estimate, not
        # the camera, is wrong (after a lost track or a slip); an outlier agrees with nothing
        self._gated_run = np.zeros(n, int)
        self._last_gated = np.full((n, 2), np.nan)
        self._stopped = np.zeros(n, bool)
        lim = exp.robots
        # bodies: contacts judged on the true poses, substep by substep (fleet.control.bodies)
        self.bodies = Bodies(n, lim.radius, lim.on_contact, None if exp.arena is None else exp.arena.area,
                             reach=2 * lim.speed * self.dt)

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

    def _watchdog(self) -> np.ndarray:
        """Robots whose command is too old (or absent) get v = omega = 0."""
        stale = (self.t - self.cmd_t) > self.exp.tracker.watchdog_s + 1e-9
        newly = stale & ~self._stopped & np.isfinite(self.cmd_t)
        self.counts["watchdog_stops"] += int(newly.sum())
        self._stopped = stale
        return stale

    def step(self) -> None:
        """Advance one tick of sim time."""
        subs = self.exp.tracker.physics_substeps
        h = self.dt / subs
        bodies = self.bodies if self.bodies.active else None
        if bodies is not None:
            bodies.near_pairs(self.state[:, :2])
        for _ in range(subs):
            stale = self._watchdog()
            still = stale if bodies is None else stale | bodies.crashed
            v = np.where(still, 0.0, self.v)
            om = np.where(still, 0.0, self.omega)
            x, y, th = arc_step(self.state[:, 0], self.state[:, 1], self.state[:, 2], v, om, h)
            new = np.stack([x, y, th], axis=1)
            if bodies is not None:
                new = self._touch(bodies, new, h)
            self.state = new
            self.t += h
            if self.noisy:
                self._sense(v, om, h)
        self.tick += 1
        self.t = self.tick * self.dt  # no drift from repeated addition

    def _touch(self, bodies: Bodies, new, h):
        """Contacts over this substep; a robot that touched (on_contact stop) stays where it
        touched, its heading as far as it had turned."""
        xy = bodies.step(self.state[:, :2], new[:, :2], self.t, self.t + h)
        self.counts["contacts"] = bodies.count
        self.counts["contact_stops"] = int(bodies.crashed.sum())
        if bodies.mode == "stop" and bodies.crashed.any():
            f = bodies.stop_at
            new = new.copy()
            new[:, :2] = xy
            new[:, 2] = np.where(f < 1.0, self.state[:, 2] + f * (new[:, 2] - self.state[:, 2]), new[:, 2])
        return new

    def stopped(self) -> np.ndarray:
        """Robots the plant holds still: watchdog-stopped, or stopped by a contact."""
        return self._stopped | self.bodies.crashed

    def _sense(self, v, om, h) -> None:
        """Odometry, camera frames and every robot's EKF, as arrays over robots."""
        odo = self.odometry.measure(v, om, self.rng, self.slips.step(self.t, h, self.rng))
        self.cameras.sample(self.t, self.state, self.rng)
        arrived = self.cameras.arrived(self.t)
        self.filter.predict(*odo, h, self._Q)
        for captured, robots, z in arrived:
            accepted, _ = self.filter.fuse(robots, z, self._R, captured)
            self.counts["fixes"] += len(robots)
            self.counts["fixes_gated"] += int(len(robots) - accepted.sum())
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

    def truth(self, rid: str) -> tuple[float, float, float, float, float]:
        """(x, y, theta, v, omega) actually executed over the last substep."""
        k = self.index[rid]
        stale = self._stopped[k] or self.bodies.crashed[k]
        return (float(self.state[k, 0]), float(self.state[k, 1]), float(self.state[k, 2]),
                0.0 if stale else float(self.v[k]), 0.0 if stale else float(self.omega[k]))
