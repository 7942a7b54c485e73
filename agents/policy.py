"""The agent's decision: the configured vision law on its measurements (pure).

Evaluates the law as its entry in fleet.control.lawbook does (the functions of
fleet.control.laws) with one weight per fresh neighbour, or a custom law's callable
(fleet.control.custom) on the same measurements as (k,) arrays. A value that is not finite
is never returned as a motion: the policy answers a stop flagged ``safe`` and says why; a
custom law that raises, returns the wrong shape or a value not finite is a stop too, its
``fault`` the count it goes to (law_error, law_nonfinite).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from fleet.control import custom, lawbook, laws
from fleet.wire.messages import AgentConfig


class Decision(NamedTuple):
    v: float
    omega: float
    safe: bool  # true: a fallback stop, not the law
    singular: bool  # law (18) printed: the denominator vanished (saturated)
    reason: str
    fault: str | None = None  # a custom law's fault: law_error | law_nonfinite (the stop's cause)


def stop(reason: str, fault: str | None = None) -> Decision:
    return Decision(0.0, 0.0, True, False, reason, fault)


def decide_custom(cfg: AgentConfig, fn, meas, omega_self: float, t: float) -> Decision:
    """A custom law's (v, omega) (+ avoidance), saturated; its faults are stops."""
    m = custom.agent_measurements(meas, cfg.speed, omega_self, t)
    try:
        v, omega = custom.call(fn, m, cfg.law.params, ())
    except custom.LawFault as exc:
        return stop(f"law {cfg.law.function} {exc}", exc.reason)
    omega = float(omega)
    if cfg.avoidance.enabled and meas:
        omega = float(omega + laws.avoidance(m.bearing, m.range, m.weights, cfg.avoidance.kappa_p, cfg.avoidance.d0))
        if not math.isfinite(omega):
            return stop("law value not finite")
    v, omega = laws.saturate(cfg.speed if v is None else float(v), omega, cfg.speed, cfg.omega_max)
    return Decision(float(v), float(omega), False, False, "law")


def decide(cfg: AgentConfig, meas, omega_self: float) -> Decision:
    """omega from the law (+ avoidance), saturated; v = the configured speed."""
    law = cfg.law
    spec = lawbook.spec(law.name)
    if not meas:
        # no neighbour in sight: keep the formation's free motion (circle at omega0, or straight)
        omega = law.omega0 if spec.family == "circular" else 0.0
        return Decision(cfg.speed, float(np.clip(omega, -cfg.omega_max, cfg.omega_max)), False, False, "alone")
    if spec.one_robot is None:
        return stop(f"law {law.name} needs headings and is for the simulator only")
    _, ranges, bearings, flows, looms = zip(*meas)  # one pass over the measurements (rid, range, bearing, flow, loom)
    beta = np.array(bearings)
    rng = np.array(ranges)
    w = np.ones(len(meas))
    got = spec.one_robot(law, (beta, rng, flows, looms, w), omega_self, cfg.omega_max)
    if isinstance(got, str):  # nothing to turn by yet (law (18) before its first flow)
        return Decision(cfg.speed, 0.0, False, False, got)
    omega, singular = got
    if cfg.avoidance.enabled:
        omega = omega + laws.avoidance(beta, rng, w, cfg.avoidance.kappa_p, cfg.avoidance.d0)
    omega = float(omega)
    if not math.isfinite(omega):
        return stop("law value not finite")
    v, omega = laws.saturate(cfg.speed, omega, cfg.speed, cfg.omega_max)
    return Decision(float(v), float(omega), False, singular, "law")
