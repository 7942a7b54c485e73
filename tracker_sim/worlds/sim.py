"""The emulated world (pure): every robot's plant (exact arcs under the held command, with its
bodies and the arena), the overhead camera and the wheel odometry of tracker_sim.sensors.

Deterministic for a seed: its only randomness is one numpy Generator, drawn in a fixed order
(the slips, the odometry, then the camera, each substep), the order the tracker drew in before
the world was split from it, so lockstep recordings are byte-identical across the split.
"""

from __future__ import annotations

import math

import numpy as np

from fleet.control.bodies import Bodies
from fleet.control.kinematics import arc_step
from tracker_sim.sensors import Cameras, Odometry, Slips


class SimWorld:
    live = False  # stepped by the tracker, not by the wall clock
    truth_source = "plant"

    def __init__(self, exp, counts: dict, log=None):  # log: the worlds' common signature; the emulator says nothing
        self.exp = exp
        self.counts = counts
        n = len(exp.robots.id_list())
        self.state = np.array([[p.x, p.y, p.theta] for p in exp.robots.poses], float)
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
        dt = 1.0 / exp.tracker.pose_hz
        # fixes come latency_s late: the filter keeps that much history to fuse them in place
        self.horizon_s = cam.latency_s + 2.0 * dt / exp.tracker.physics_substeps
        self.R, self.Q = self.cameras.measurement_cov(), self.odometry.input_cov()  # constant for the run
        self.fix_sigma = (cam.sigma_xy, math.radians(cam.sigma_theta_deg))
        # a new track starts with the camera's own uncertainty, its bias and correlated error included
        self.P_new = np.diag([cam.sigma_xy ** 2 + cam.bias_xy ** 2 + cam.correlated_xy ** 2] * 2
                             + [math.radians(cam.sigma_theta_deg) ** 2 + math.radians(cam.bias_theta_deg) ** 2
                                + math.radians(cam.correlated_theta_deg) ** 2])
        # consecutive fixes of one robot agree within this: white noise of two fixes (4 sigma), the
        # correlated error's change and the motion between frames
        self.agree_m = 4 * math.sqrt(2) * cam.sigma_xy + cam.correlated_xy + 2 * exp.robots.speed / cam.rate_hz
        lim = exp.robots
        # bodies: contacts judged on the true poses, substep by substep (fleet.control.bodies)
        self.bodies = Bodies(n, lim.radius, lim.on_contact, None if exp.arena is None else exp.arena.area,
                             reach=2 * lim.speed * dt)

    def begin_tick(self) -> None:
        if self.bodies.active:
            self.bodies.near_pairs(self.state[:, :2])

    def held(self) -> np.ndarray:
        return self.bodies.crashed

    def move(self, v, om, t: float, h: float) -> None:
        """One substep of the plant from time t: exact arcs, then the contacts over it."""
        new = np.empty_like(self.state)
        new[:, 0], new[:, 1], new[:, 2] = arc_step(self.state[:, 0], self.state[:, 1], self.state[:, 2], v, om, h)
        if self.bodies.active:
            new = self._touch(new, t, h)
        self.state = new

    def _touch(self, new, t: float, h: float):
        """Contacts over this substep; a robot that touched (on_contact stop) stays where it
        touched, its heading as far as it had turned."""
        bodies = self.bodies
        xy = bodies.step(self.state[:, :2], new[:, :2], t, t + h)
        self.counts["contacts"] = bodies.count
        stopped = int(np.count_nonzero(bodies.crashed))
        self.counts["contact_stops"] = stopped
        if bodies.mode == "stop" and stopped:
            f = bodies.stop_at
            new = new.copy()
            new[:, :2] = xy
            new[:, 2] = np.where(f < 1.0, self.state[:, 2] + f * (new[:, 2] - self.state[:, 2]), new[:, 2])
        return new

    def sense(self, v, om, t: float, h: float):
        """What the sensors report over the substep ending at t: odometry (v, omega) and the
        camera frames delivered by t, [(capture time, robots, fixes)]."""
        odo = self.odometry.measure(v, om, self.rng, self.slips.step(t, h, self.rng))
        self.cameras.sample(t, self.state, self.rng)
        return odo, self.cameras.arrived(t)
