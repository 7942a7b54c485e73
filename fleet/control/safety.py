"""The safety filter: a discrete-time control barrier function on every robot (pure numpy).

Robot i and a robot j within the proximity sensor's range, centres p_i, p_j, offset
Delta = p_i - p_j, safe distance D (2 r + margin + what both travel during the command
latency): the barrier h = |Delta|^2 - D^2 >= 0. Over one tick tau with (v, omega) held, the
exact arc moves robot i by v * g_i, where

    g_i = tau * sinc(omega_i tau / 2) * (cos(theta_i + omega_i tau / 2), sin(...)),

linear in v for the omega the robot will turn at (the law's, saturated). Then
|Delta'|^2 >= |Delta|^2 + 2 Delta . (v_i g_i - v_j g_j), and the tick keeps
h' >= (1 - alpha) h if each robot takes half of it (Wang, Ames and Egerstedt's reciprocal
split, IEEE T-RO 2017):

    2 v_i Delta . g_i >= -alpha max(h, 0) / 2,      alpha = 1 - exp(-gain tau).

Inside the safe distance (h < 0: a start closer than D, or an estimate error) the constraint
asks only that the pair not close in (h' >= h), never a recovery faster than the robots can
drive (which would leave no speed at all and stall them there for good); the law's motion
takes them apart.
Each robot needs only its own pose and the neighbour's position, never its heading or
command. The own heading is known to heading_error: the constraint holds for every heading
within it (the term 2 |v| |Delta| |g| 2 sin(error / 2), a bound on |Delta . (g_true - g)|). Each constraint is an interval of v; the
filter takes the v nearest the law's within all of them and the robot's limits
|v| <= v_max (a quadratic programme in one variable: a clip), and leaves omega to the law,
so the robot keeps turning while it brakes. In every state v = 0 satisfies every
constraint: the filter is always feasible, and saturation to |v| <= v_max never breaks it.
When nothing but v = 0 is allowed the robot brakes and turns as its law says, until it faces
a way out. (``combine`` still brakes if the intervals ever failed to meet, which the
constraints above cannot produce: counted as infeasible.) An arena edge n . p <= c is a barrier the robot
takes whole: v n . g <= alpha (c - r - margin / 2 - v_max latency - n . p).

With no robot in range and no arena the law's command passes unchanged, bit for bit.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np


class Barrier(NamedTuple):
    distance: float  # D: the centre distance kept [m]
    wall: float  # how far a centre keeps from an arena edge [m]
    tau: float  # one tick [s]
    alpha: float  # the share of h a tick may lose
    sin_err: float  # |g_true - g| / |g| at the own heading error allowed for: 2 sin(error / 2)
    range: float  # proximity sensor range [m]
    v_max: float  # |v| limit [m/s]
    arena: tuple[float, float, float, float] | None = None

    @classmethod
    def of(cls, exp) -> "Barrier":
        return cls.make(exp.safety, exp.robots.radius, exp.robots.speed, exp.tracker.pose_hz, exp.latency_s(),
                        None if exp.arena is None else exp.arena.area)

    @classmethod
    def make(cls, sf, radius: float, speed: float, pose_hz: float, latency_s: float, arena=None) -> "Barrier":
        """From the config's numbers (an Experiment's, or an AgentConfig's: the same formula)."""
        tau = 1.0 / pose_hz
        return cls(2 * radius + sf.margin + 2 * speed * latency_s, radius + sf.margin / 2 + speed * latency_s, tau,
                   1.0 - math.exp(-sf.gain * tau), 2 * math.sin(math.radians(sf.heading_error_deg) / 2), sf.range,
                   speed, None if arena is None else tuple(arena))


def displacement(theta, omega, tau: float):
    """g: where one tick of the exact arc takes a robot per unit speed, (..., 2)."""
    half = np.asarray(omega, float) * (tau / 2)
    small = np.abs(half) < 1e-9
    sinc = np.where(small, 1.0, np.sin(half) / np.where(small, 1.0, half))
    heading = np.asarray(theta, float) + half
    return np.stack([tau * sinc * np.cos(heading), tau * sinc * np.sin(heading)], axis=-1)


def _interval(ag, spread, b):
    """The v with v * (ag -/+ spread) >= b (the sign of v choosing the term), for b <= 0 (every
    constraint here: the barriers enter as max(h, 0)): an interval [lo, hi] that holds 0.
    ag, spread, b arrays of one shape; spread >= 0."""
    a_pos, a_neg = ag - spread, ag + spread  # the worst heading for v >= 0 and for v <= 0
    with np.errstate(divide="ignore", invalid="ignore"):
        hi = np.where(a_pos < 0, b / np.where(a_pos < 0, a_pos, -1.0), np.inf)
        lo = np.where(a_neg > 0, b / np.where(a_neg > 0, a_neg, 1.0), -np.inf)
    return lo, hi


class Filtered(NamedTuple):
    v: np.ndarray | float
    active: np.ndarray | bool  # the filter changed v
    infeasible: np.ndarray | bool  # no v met every constraint: braked
    near: np.ndarray | int  # robots within range


def pair_limits(bar: Barrier, delta, in_range, g):
    """(lo, hi) on v from each pair: delta (..., k, 2) own centre minus the other's, in_range
    (..., k) bool, g (..., 2) the own displacement per unit speed. Out of range: (-inf, inf)."""
    dx, dy = delta[..., 0], delta[..., 1]
    gx, gy = g[..., 0][..., None], g[..., 1][..., None]
    d2 = dx * dx + dy * dy
    h = d2 - bar.distance * bar.distance
    g_norm = np.hypot(gx, gy)
    ag = 2.0 * (dx * gx + dy * gy)
    spread = 2.0 * np.sqrt(d2) * g_norm * bar.sin_err
    lo, hi = _interval(ag, spread, -bar.alpha * np.maximum(h, 0.0) / 2.0)
    return np.where(in_range, lo, -np.inf), np.where(in_range, hi, np.inf)


def wall_limits(bar: Barrier, xy, g):
    """(lo, hi) on v from the four arena edges for centres xy (..., 2)."""
    x0, x1, y0, y1 = bar.arena
    w = bar.wall
    gx, gy = g[..., 0], g[..., 1]
    g_norm = np.hypot(gx, gy)
    lo, hi = np.full(np.shape(gx), -np.inf), np.full(np.shape(gx), np.inf)
    # edge: (the outward normal's component of g, of p, the edge's offset c)
    for ng, npos, c in ((gx, xy[..., 0], x1), (-gx, -xy[..., 0], -x0), (gy, xy[..., 1], y1), (-gy, -xy[..., 1], -y0)):
        h = c - w - npos
        lo_k, hi_k = _interval(-ng, g_norm * bar.sin_err, -bar.alpha * np.maximum(h, 0.0))
        lo, hi = np.maximum(lo, lo_k), np.minimum(hi, hi_k)
    return lo, hi


def combine(v_nom, lo, hi, v_max):
    """The v nearest v_nom within [lo, hi] and |v| <= v_max; brake (0) when they do not meet."""
    lo_all, hi_all = np.maximum(lo, -v_max), np.minimum(hi, v_max)
    infeasible = lo_all > hi_all
    v = np.where(infeasible, 0.0, np.clip(v_nom, np.minimum(lo_all, hi_all), hi_all))
    return v, infeasible


def filter_one(bar: Barrier, v_nom: float, omega: float, xy, theta: float, others) -> Filtered:
    """One robot's filter (an agent's): its own fused pose, the law's (v, omega), and the fused
    positions (k, 2) of the robots its proximity sensor reports."""
    others = np.asarray(others, float).reshape(-1, 2)
    own = np.asarray(xy, float)
    delta = own[None, :] - others
    in_range = np.hypot(delta[:, 0], delta[:, 1]) <= bar.range
    if not in_range.any() and bar.arena is None:
        return Filtered(v_nom, False, False, 0)  # nothing near: the law's command, untouched
    g = displacement(theta, omega, bar.tau)
    lo, hi = pair_limits(bar, delta, in_range, g)
    lo, hi = (np.max(lo, initial=-np.inf), np.min(hi, initial=np.inf))
    if bar.arena is not None:
        wlo, whi = wall_limits(bar, own, g)
        lo, hi = max(lo, float(wlo)), min(hi, float(whi))
    v, infeasible = combine(v_nom, lo, hi, bar.v_max)
    v = float(v)
    return Filtered(v, v != v_nom, bool(infeasible), int(in_range.sum()))


def filter_all(bar: Barrier, v_nom, omega, xy, theta) -> Filtered:
    """Every robot's filter at once (fleet sim, the reference): xy (..., n, 2), theta and
    omega (..., n); each robot sees the others within range, as its sensor would."""
    delta = xy[..., :, None, :] - xy[..., None, :, :]  # (..., n, n, 2): own minus the other's
    n = xy.shape[-2]
    in_range = (np.hypot(delta[..., 0], delta[..., 1]) <= bar.range) & ~np.eye(n, dtype=bool)
    near = in_range.sum(axis=-1)
    v_nom = np.broadcast_to(np.asarray(v_nom, float), np.shape(theta))
    if not in_range.any() and bar.arena is None:
        return Filtered(v_nom, np.zeros(np.shape(theta), bool), np.zeros(np.shape(theta), bool), near)
    g = displacement(theta, omega, bar.tau)
    lo, hi = pair_limits(bar, delta, in_range, g)
    lo, hi = lo.max(axis=-1), hi.min(axis=-1)
    if bar.arena is not None:
        wlo, whi = wall_limits(bar, xy, g)
        lo, hi = np.maximum(lo, wlo), np.minimum(hi, whi)
    v, infeasible = combine(v_nom, lo, hi, bar.v_max)
    none_near = (near == 0) if bar.arena is None else np.zeros(np.shape(theta), bool)
    v = np.where(none_near, v_nom, v)
    return Filtered(v, v != v_nom, infeasible & ~none_near, near)
