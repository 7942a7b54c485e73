"""Reference simulator: all robots in one process, vectorised, deterministic (no network).

The state is (x, y, theta) per robot at constant speed v. integrator 'rk4' evaluates the
law at every Runge-Kutta stage (the paper's continuous-time closed loop); 'zoh' holds the
law over each step and integrates exact arcs, as the networked tracker does in lockstep.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from fleet.config import Experiment, resolve
from fleet.formation import formation_omega
from fleet.kinematics import arc_step, rk4_step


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
