"""The strict criterion's tolerances, from the fused pose error the robots steer on (pure).

A robot steers on its fused pose, so the truth holds a formation no more precisely than the
tracker tells each robot where it is: with a fused position error e_xy and heading error
e_theta (RMS, tracker_sim.calibration), a robot's true circle centre c = x + (v/omega0) n(theta)
sits off the one it steers to by e_c = sqrt(e_xy^2 + (r e_theta)^2) (r = v/|omega0|), its
distance to the common centre off r by as much, its phase about the centre off by e_c / r, and
a gap between two phases by sqrt(2) e_c / r. The parallel law (18) turns each robot to its
neighbours' velocities as its estimator fits them to their fused positions (error e_v, of a
velocity v): its heading is off by e_h = sqrt(e_theta^2 + (e_v / v)^2 / d) over d neighbours
on average. Each tolerance is NOISE_FACTOR (3) times that error, never below the paper's (5 cm, 5 cm, 5 deg; 2 deg for headings): 3 RMS is passed by a
formed fleet in all but ~1e-4 of robot-samples, while a formation that is off by more than the
tracker can explain still fails. docs/design.md, Criterion, has the derivation and the sweep
that checks it.

A tolerance the user sets in the YAML is used as set. A derived one is capped where a larger
value would no longer mean the formation (a quarter of the radius, a third of a phase gap,
10 deg of heading); a capped tolerance is reported as such: that tracker cannot judge it.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from fleet.config import Experiment

NOISE_FACTOR = 3.0
FLOOR = {"centre": 0.05, "radius": 0.05, "spacing": math.radians(5.0), "heading": math.radians(2.0)}
HEADING_CAP = math.radians(10.0)


@dataclass(frozen=True)
class Tolerances:
    centre: float  # max distance of a centre from their mean [m]
    radius: float  # max |distance to the centre - target radius| [m]
    spacing: float  # max deviation of a phase gap from 2 pi / n [rad]
    heading: float  # parallel: max heading deviation from the mean [rad]
    error_xy: float  # the fused position error they follow from [m] (0: exact poses)
    error_theta: float  # ... and heading error [rad]
    error_velocity: float  # ... and of the velocity fitted to fused positions [m/s]
    centre_error: float  # e_c [m]
    heading_error: float  # e_h [rad]
    sensed: str  # where the error comes from
    factor: float
    how: dict  # each tolerance: "paper", "noise", "set" or "capped"
    spacing_arc: float = 0.0  # noise_factor x sqrt 2 x e_c [m]: with criterion.radius any, the spacing
    # tolerance at a sample of radius r is max(spacing, spacing_arc / r), capped at a third of a gap

    def as_dict(self) -> dict:
        return asdict(self)


def exact(exp: Experiment) -> Tolerances:
    """fleet sim's: the robots steer on the exact poses."""
    return derive(exp, 0.0, 0.0, "exact poses (fleet sim)", 0.0)


def for_tracker(exp: Experiment) -> Tolerances:
    """A networked run's: the robots steer on the configured tracker's fused poses."""
    from tracker_sim.calibration import fused_error

    err = fused_error(exp)
    if exp.world.kind == "ros2":
        sensed = "the mocap noise the ROS 2 world's EKF is told (world.ros2.fix_sigma_*)"
    elif exp.noise.enabled:
        sensed = "the configured tracker (tracker_sim.calibration)"
    else:
        sensed = "exact poses (noise off)"
    return derive(exp, err.xy, err.theta, sensed, err.velocity)


def derive(exp: Experiment, error_xy: float, error_theta: float, sensed: str,
           error_velocity: float = 0.0) -> Tolerances:
    c = exp.criterion
    k = c.noise_factor
    n = exp.robots.n
    ring = c.radius  # positions alone on a circle (a law without omega0): no heading enters the centre
    circling = exp.law.circling and ring is None
    r = exp.robots.speed / abs(exp.law.omega0) if circling else float(ring) if isinstance(ring, float) else 0.0
    ec = math.hypot(error_xy, r * error_theta) if ring is None else error_xy
    eh = error_theta
    if exp.law.name == "parallel-vision":  # the flow it turns by is fitted to fused positions
        degree = exp.graph().mean_degree()
        eh = math.sqrt(error_theta ** 2 + (error_velocity / exp.robots.speed) ** 2 / degree)
    want = {"centre": k * ec, "radius": k * ec, "spacing": k * math.sqrt(2.0) * ec / r if r else 0.0,
            "heading": k * eh}
    caps = {"centre": r / 4, "radius": r / 4, "spacing": 2 * math.pi / n / 3, "heading": HEADING_CAP}
    if ring == "any":  # the radius is the run's: the radius tolerance is the noise's alone, spacing per sample
        caps["centre"] = caps["radius"] = math.inf
    set_by_user = {"centre": c.center_tol, "radius": c.radius_tol,
                   "spacing": None if c.spacing_tol_deg is None else math.radians(c.spacing_tol_deg),
                   "heading": None if c.heading_tol_deg is None else math.radians(c.heading_tol_deg)}
    out, how = {}, {}
    for name, floor in FLOOR.items():
        if set_by_user[name] is not None:
            out[name], how[name] = set_by_user[name], "set"
        else:
            out[name] = max(floor, min(want[name], caps[name]))
            how[name] = ("capped" if want[name] > max(caps[name], floor)
                         else "noise" if want[name] > floor else "paper")
    return Tolerances(out["centre"], out["radius"], out["spacing"], out["heading"], error_xy, error_theta,
                      error_velocity, ec, eh, sensed, k, how, k * math.sqrt(2.0) * ec)


def describe(tol: dict, kind: str) -> str:
    """One line of what the strict criterion asks and why (tol: Tolerances.as_dict())."""
    how = tol["how"]
    if kind == "circle":
        parts = [f"centre spread < {tol['centre'] * 100:.1f} cm", f"radius +- {tol['radius'] * 100:.1f} cm",
                 f"spacing +- {math.degrees(tol['spacing']):.1f} deg"]
        names = ("centre", "radius", "spacing")
    else:
        parts = [f"heading spread < {math.degrees(tol['heading']):.1f} deg"]
        names = ("heading",)
    kinds = {how[n] for n in names}
    if kinds == {"set"}:
        return (f"strict     {', '.join(parts)} = as set in the criterion (the fused error: "
                f"{tol['error_xy'] * 100:.1f} cm, {math.degrees(tol['error_theta']):.1f} deg, {tol['sensed']})")
    if tol["error_xy"] == 0 and tol["error_theta"] == 0:
        why = f"the paper's tolerances ({tol['sensed']})"
    else:
        err = (f"{tol['error_xy'] * 100:.1f} cm, {math.degrees(tol['error_theta']):.1f} deg from "
               f"{tol['sensed']}")
        if kinds <= {"paper", "set"}:
            why = f"the paper's tolerances: {tol['factor']:g} x the fused error ({err}) is within them"
        elif kind == "circle":
            why = f"{tol['factor']:g} x the fused centre error {tol['centre_error'] * 100:.1f} cm ({err})"
        elif tol["heading_error"] > tol["error_theta"]:
            why = (f"{tol['factor']:g} x the heading error {math.degrees(tol['heading_error']):.1f} deg ({err}; "
                   f"velocities fitted to fused positions {tol['error_velocity'] * 100:.1f} cm/s off)")
        else:
            why = f"{tol['factor']:g} x the fused heading error ({err})"
    if "set" in kinds:
        why += "; " + ", ".join(n for n in names if how[n] == "set") + " as set in the criterion"
    if "capped" in kinds:
        why += ("; CAPPED: " + ", ".join(n for n in names if how[n] == "capped")
                + " would need more than the formation allows: this tracker is too coarse to judge it")
    return f"strict     {', '.join(parts)} = {why}"
