"""Reference simulator: all robots in one process, vectorised, deterministic (no network).

The state is (x, y, theta) per robot at constant speed v. integrator 'rk4' evaluates the
law at every Runge-Kutta stage (the paper's continuous-time closed loop); 'zoh' holds the
law over each step and integrates exact arcs, as the networked tracker does in lockstep.

``formation_omega`` is the configured law evaluated for all robots at once from exact states.
The agents evaluate the same law functions (fleet.control.laws) from estimated measurements,
one robot at a time; this is the reference they are checked against.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from fleet.config import Experiment, resolve
from fleet.control import laws
from fleet.control.kinematics import arc_step, rk4_step
from fleet.control.measurements import all_pairs


class Output(NamedTuple):
    omega: np.ndarray  # saturated turn rates [rad/s]
    singular: int  # robots whose law (18) denominator vanished this step
    saturated: int  # robots clipped to omega_max


def formation_omega(exp: Experiment, adjacency, xy, theta, omega_now) -> Output:
    """omega of every robot: formation law (+ avoidance term (22) if enabled), saturated.

    omega_now is the turn rate each robot is executing; it enters the optical flow the
    vision laws measure.
    """
    law = exp.law
    speed = exp.robots.speed
    singular = np.zeros(len(theta), bool)
    need_vis = law.name in ("parallel-vision", "circular-vision", "parallel-normalized") or exp.avoidance.enabled
    vis = all_pairs(xy, theta, speed, omega_now) if need_vis else None
    if law.name == "parallel-heading":
        om = laws.parallel_heading(theta, adjacency, law.kappa)
    elif law.name == "parallel-normalized":
        om = laws.parallel_normalized(theta, vis.range, adjacency, law.kappa)
    elif law.name == "parallel-vision":
        if law.form == "printed":
            om, singular = laws.parallel_vision_printed(
                vis.bearing, vis.flow, vis.loom, adjacency, law.kappa, exp.robots.omega_max, law.singular_eps
            )
        else:
            om = laws.parallel_vision(vis.bearing, vis.flow, vis.loom, adjacency, law.kappa, omega_now)
    elif law.name == "circular-heading":
        om = laws.circular_heading(theta, adjacency, law.kappa, law.omega0)
    elif law.name == "circular-vision":
        om = laws.circular_vision(vis.bearing, adjacency, law.kappa, law.omega0)
    else:  # pragma: no cover - the config refuses other names
        raise ValueError(law.name)
    if exp.avoidance.enabled:
        av = exp.avoidance
        om = om + laws.avoidance(vis.bearing, vis.range, adjacency, av.kappa_p, av.d0)
    bad = ~np.isfinite(om)
    om = np.where(bad, 0.0, om)
    clipped = np.clip(om, -exp.robots.omega_max, exp.robots.omega_max)
    return Output(clipped, int(singular.sum()), int(np.sum(clipped != om)))


@dataclass
class SimResult:
    """Sampled ground truth: t (T,), xy (T, n, 2), theta (T, n), omega (T, n)."""

    exp: Experiment
    t: np.ndarray
    xy: np.ndarray
    theta: np.ndarray
    omega: np.ndarray
    counts: dict = field(default_factory=dict)


def simulate(exp: Experiment, progress=None) -> SimResult:
    """Run the experiment for duration_s with step dt_s; sample truth at record.truth_hz."""
    exp = resolve(exp)
    adj = exp.graph().adjacency()
    poses = exp.robots.poses
    n = len(poses)
    speed = exp.robots.speed
    state = np.array([[p.x, p.y, p.theta] for p in poses], float)
    dt = exp.dt_s
    steps = int(round(exp.duration_s / dt))
    every = max(1, int(round(1.0 / (exp.record.truth_hz * dt))))
    omega = np.zeros(n)
    ts, xys, ths, oms = [], [], [], []
    counts = {"steps": 0, "singular": 0, "saturated": 0}

    def deriv(_t, s):
        out = formation_omega(exp, adj, s[:, :2], s[:, 2], omega)
        return np.stack([speed * np.cos(s[:, 2]), speed * np.sin(s[:, 2]), out.omega], axis=1)

    for k in range(steps + 1):
        out = formation_omega(exp, adj, state[:, :2], state[:, 2], omega)
        omega = out.omega
        if k % every == 0:
            ts.append(k * dt)
            xys.append(state[:, :2].copy())
            ths.append(state[:, 2].copy())
            oms.append(omega.copy())
            if progress is not None:
                progress(k * dt, state)
        if k == steps:
            break
        counts["steps"] += 1
        counts["singular"] += out.singular
        counts["saturated"] += out.saturated
        if exp.integrator == "zoh":
            x, y, th = arc_step(state[:, 0], state[:, 1], state[:, 2], speed, omega, dt)
            state = np.stack([x, y, th], axis=1)
        else:
            state = rk4_step(deriv, state, k * dt, dt)
    return SimResult(exp, np.array(ts), np.array(xys), np.array(ths), np.array(oms), counts)
