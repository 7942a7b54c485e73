"""The configured law evaluated for all robots at once from exact states (the sim's policy).

The agents evaluate the same law functions (fleet.control.laws) from estimated measurements,
one robot at a time; this module is the reference they are checked against.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from fleet.config import Experiment
from fleet.control import laws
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
