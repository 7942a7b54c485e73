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

from fleet.config import Experiment

CALIBRATION_ROBOTS = 16  # enough draws of the per-robot bias for an RMS within ~20 %
CALIBRATION_S = 40.0  # 40 correlation times of the default correlated error, two lost tracks or so
SETTLE_S = 5.0  # the EKF's convergence from its first fix, not part of the steady error
CALIBRATION_SEED = 20261220


def fused_error(exp: Experiment) -> tuple[float, float]:
    """(position error [m], heading error [rad]) RMS of the fused poses the configured tracker
    publishes: the 2-D distance and the angle between fused pose and truth. (0, 0) when the
    tracker publishes the truth (noise off)."""
    if exp.world.kind == "ros2":
        r = exp.world.ros2
        return math.sqrt(2.0) * r.fix_sigma_xy, math.radians(r.fix_sigma_theta_deg)
    if not exp.noise.enabled:
        return 0.0, 0.0
    circling = exp.law.name.startswith("circular")
    return _measured(exp.noise.model_dump_json(), exp.tracker.model_dump_json(), exp.robots.speed,
                     exp.law.omega0 if circling else 0.0, exp.robots.omega_max)


@functools.lru_cache(maxsize=32)
def _measured(noise_json: str, tracker_json: str, speed: float, omega0: float, omega_max: float):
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
    ticks = int(round(CALIBRATION_S * core.exp.tracker.pose_hz))
    settle = int(round(SETTLE_S * core.exp.tracker.pose_hz))
    sq_xy = sq_th = 0.0
    count = 0
    for k in range(ticks):
        for i, rid in enumerate(core.ids):
            # the arcs the experiment drives, and some turning about them (a formation forming)
            core.set_command(rid, speed, omega0 + 0.1 * math.sin(0.05 * k + i), core.t)
        core.step()
        if k < settle:
            continue
        for rid in core.ids:
            est, (x, y, th, _v, _w) = core.estimate(rid), core.truth(rid)
            sq_xy += (est.x - x) ** 2 + (est.y - y) ** 2
            sq_th += math.remainder(est.theta - th, 2 * math.pi) ** 2
            count += 1
    return math.sqrt(sq_xy / count), math.sqrt(sq_th / count)
