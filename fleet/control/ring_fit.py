"""Which circles the safety filter lets robots hold (pure): the config's feasibility check.

A balanced circle of n robots is a formation the fleet can hold under the filter only if it is
a fixed point of it: every robot, driving the law's (v, omega0) with the next one a chord
2 r sin(pi / n) ahead, passes the filter untouched. Bodies the safe distance D apart are not
enough: each robot counts only on its own half of each pair's barrier, so one following
another at speed is braked closer than following_distance (0.50 m at the defaults, D 0.38 m);
braked, the circle's robots turn tighter, close in and are braked more. docs/safety.md,
Feasibility.
"""

from __future__ import annotations

import math

import numpy as np

from fleet.control.safety import Barrier, filter_one


def following_distance(bar: Barrier, speed: float) -> float:
    """The centre distance below which the filter brakes a robot driving at speed straight at
    another (the one ahead may stop: each robot takes its own half of the barrier), from the
    brake-only interval of pair_limits solved for hi = speed:
    alpha (d^2 - D^2) / 2 = 2 speed d |g| (1 + sin_err), |g| = tau."""
    a, b = bar.alpha, 4.0 * speed * bar.tau * (1.0 + bar.sin_err)
    return (b + math.sqrt(b * b + 4.0 * a * a * bar.distance ** 2)) / (2.0 * a)


def ring_untouched(bar: Barrier, n: int, radius: float, speed: float) -> bool:
    """Whether the balanced circle of n robots (radius, speed, turning at speed / radius, each
    robot's law command exactly that) is a fixed point of the filter: every robot's command
    passes unchanged. A circle it would brake cannot be held (its robots slow, their circles
    shrink, they close in) and is no formation to ask for. The filter's own arithmetic, on one
    robot (the ring is symmetric), walls aside."""
    phase = np.arange(n) * (2.0 * math.pi / n)
    xy = radius * np.stack([np.cos(phase), np.sin(phase)], axis=-1)
    omega = speed / radius
    f = filter_one(bar._replace(arena=None), speed, omega, xy[0], math.pi / 2, xy[1:])
    return f.v == speed and f.omega == omega


def ring_capacity(bar: Barrier, radius: float, speed: float, at_most: int) -> int:
    """The most robots (up to at_most) whose balanced circle of this radius the filter leaves
    untouched (fewer robots, wider gaps: monotone)."""
    n = at_most
    while n > 1 and not ring_untouched(bar, n, radius, speed):
        n -= 1
    return n


def ring_radius(bar: Barrier, n: int, speed: float) -> float:
    """The smallest circle radius (to 1 mm) whose balanced circle of n robots the filter leaves
    untouched."""
    chord = 2.0 * math.sin(math.pi / max(n, 2))
    lo, hi = bar.distance / chord, max(bar.distance, following_distance(bar, speed)) / chord  # braked at lo
    while not ring_untouched(bar, n, hi, speed):
        lo, hi = hi, hi * 1.25
    while hi - lo > 1e-3:
        mid = (lo + hi) / 2
        lo, hi = (lo, mid) if ring_untouched(bar, n, mid, speed) else (mid, hi)
    return hi
