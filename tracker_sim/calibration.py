"""The fused pose error a configured tracker gives, measured on the tracker itself.

The formation criterion's tolerances follow from it (fleet.analysis.tolerances): the robots
steer on fused poses, so the truth can hold a formation no more precisely than the tracker
tells each robot where it is. The emulated tracker's error is measured by running its own core
(TrackerCore over the sim world: the configured camera, odometry, biases, correlated error,
lost tracks, slips and EKF) open loop for CALIBRATION_ROBOTS robots driving the experiment's
arcs, with a fixed seed, so the figure is a property of the configuration, the same for every
seed, run and analysis of it. A ROS 2 world's error is what its EKF is told the mocap gives.
"""

from __future__ import annotations

import functools
import json
import math
from typing import NamedTuple

import numpy as np

from fleet.config import Experiment

CALIBRATION_ROBOTS = 16  # enough draws of the per-robot bias for an RMS within ~20 %
CALIBRATION_S = 40.0  # 40 correlation times of the default correlated error, two lost tracks or so
SETTLE_S = 5.0  # the EKF's convergence from its first fix, not part of the steady error
CALIBRATION_SEED = 20261220


class FusedError(NamedTuple):
    xy: float  # RMS distance of the fused position from the truth [m]
    theta: float  # RMS fused heading error [rad]
    velocity: float  # RMS error of a velocity fitted to the fused positions over the agent's window [m/s]


def fused_error(exp: Experiment) -> FusedError:
    """The RMS error of the fused poses the configured tracker publishes, and of the velocity an
    agent's estimator fits to them (least squares over agent.derivative_window_s, as the flow
    and loom of law (18) are). Zeros when the tracker publishes the truth (noise off)."""
    if exp.world.kind == "ros2":
        r = exp.world.ros2
        # a fix's white error through a least-squares slope of N points over the window
        window = exp.agent.derivative_window_s
        points = max(2, int(round(window * exp.tracker.pose_hz)))
        slope = math.sqrt(2.0 * 12.0 / (points * window ** 2)) * r.fix_sigma_xy
        return FusedError(math.sqrt(2.0) * r.fix_sigma_xy, math.radians(r.fix_sigma_theta_deg), slope)
    if not exp.noise.enabled:
        return FusedError(0.0, 0.0, 0.0)
    circling = exp.law.circling
    return _measured(exp.noise.model_dump_json(), exp.tracker.model_dump_json(), exp.robots.speed,
                     exp.law.omega0 if circling else 0.0, exp.robots.omega_max, exp.agent.derivative_window_s)


@functools.lru_cache(maxsize=32)
def _measured(noise_json: str, tracker_json: str, speed: float, omega0: float, omega_max: float,
              window_s: float) -> FusedError:
    from tracker_sim.core import TrackerCore

    n = CALIBRATION_ROBOTS
    spacing = 4.0 * max(speed / abs(omega0) if omega0 else 1.0, 0.5)  # arcs that never meet (no bodies anyway)
    doc = {"name": "calibration", "seed": CALIBRATION_SEED, "duration_s": CALIBRATION_S + 1.0,
           "robots": {"count": n, "speed": speed, "omega_max": omega_max, "radius": 0.0,
                      "poses": [{"x": spacing * (k % 4), "y": spacing * (k // 4), "theta": 0.7 * k}
                                for k in range(n)]},
           "topology": "complete", "law": {"name": "parallel-vision", "kappa": -0.1},
           "noise": json.loads(noise_json), "tracker": json.loads(tracker_json)}
    core = TrackerCore(Experiment.model_validate(doc))
    hz = core.exp.tracker.pose_hz
    ticks, settle = int(round(CALIBRATION_S * hz)), int(round(SETTLE_S * hz))
    est = np.zeros((ticks - settle, n, 3))
    true = np.zeros((ticks - settle, n, 3))
    for k in range(ticks):
        for i, rid in enumerate(core.ids):
            # the arcs the experiment drives, and some turning about them (a formation forming)
            core.set_command(rid, speed, omega0 + 0.1 * math.sin(0.05 * k + i), core.t)
        core.step()
        if k < settle:
            continue
        for i, rid in enumerate(core.ids):
            e = core.estimate(rid)
            est[k - settle, i] = (e.x, e.y, e.theta)
            true[k - settle, i] = core.truth(rid)[:3]
    exy = float(np.sqrt(np.mean(np.sum((est[..., :2] - true[..., :2]) ** 2, axis=-1))))
    eth = float(np.sqrt(np.mean(np.angle(np.exp(1j * (est[..., 2] - true[..., 2]))) ** 2)))
    # the least-squares slope over the window, fitted to the fused and to the true positions
    w = max(2, int(round(window_s * hz)))
    tt = (np.arange(w) - (w - 1) / 2) / hz
    kernel = tt / np.sum(tt * tt)
    err = est[..., :2] - true[..., :2]
    slopes = np.lib.stride_tricks.sliding_window_view(err, w, axis=0) @ kernel  # (windows, n, 2)
    ev = float(np.sqrt(np.mean(np.sum(slopes ** 2, axis=-1))))
    return FusedError(exy, eth, ev)
