"""Formation metrics from ground truth (pure numpy).

Shapes: xy (n, 2) [m], theta (n,) [rad]. Time series functions take (T, n, ...) arrays.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from fleet.control.laws import pair_potential
from fleet.control.geometry import perp, unit, wrap_angle


def order_parameter(theta) -> float:
    """R = |mean exp(i theta)|: 1 when headings agree. Equals |p| of Appendix B, since
    p = mean(z_i) with z_i = -v_i_perp, a rotation of each heading by -90 deg."""
    theta = np.asarray(theta, float)
    return float(np.abs(np.mean(np.exp(1j * theta))))


def centres(xy, theta, speed, omega0):
    """Circle centres c_i = r_i + (v/omega0) v_i_perp (Fig. 2, with speed v)."""
    return np.asarray(xy, float) + (speed / omega0) * perp(unit(theta))


class CircleFit(NamedTuple):
    centre: np.ndarray  # mean of the c_i [m]
    spread: float  # max |c_i - centre| [m]
    radius: float  # mean |r_i - centre| [m]
    radius_error: float  # max | |r_i - centre| - v/|omega0| | [m]
    spacing_error: float  # max |sorted phase gap - 2 pi / n| [rad]
    phases: np.ndarray  # phase of each robot around centre [rad]


def circle_fit(xy, theta, speed, omega0, radius: float | None = None) -> CircleFit:
    """How close the robots are to one common circle of radius v/|omega0| (or ``radius``, the
    target under avoidance, as series() takes it), evenly spaced."""
    xy = np.asarray(xy, float)
    target = speed / abs(omega0) if radius is None else float(radius)
    c = xy + math.copysign(target, omega0) * perp(unit(theta))
    centre = c.mean(axis=0)
    spread = float(np.max(np.linalg.norm(c - centre, axis=1)))
    d = np.linalg.norm(xy - centre, axis=1)
    rel = xy - centre
    phases = np.arctan2(rel[:, 1], rel[:, 0])
    n = len(phases)
    s = np.sort(np.mod(phases, 2 * math.pi))
    gaps = np.diff(np.concatenate([s, [s[0] + 2 * math.pi]]))
    spacing = float(np.max(np.abs(gaps - 2 * math.pi / n))) if n > 1 else 0.0
    return CircleFit(centre, spread, float(d.mean()), float(np.max(np.abs(d - target))), spacing, phases)


def ring_polygon(phases, omega0=1.0) -> tuple[int, float]:
    """The polygon {n/d} of robots in ring order (Sec. III-B) from their phases.

    d = n * gap / (2 pi), where gap is the phase step from robot i to i+1 measured in the
    direction opposite to the motion (the paper's clockwise R_alpha for counter-clockwise
    circling); returns (d, worst deviation of any ring step from 2 pi d / n [rad]).
    """
    phases = np.asarray(phases, float)
    n = len(phases)
    sign = -1.0 if omega0 > 0 else 1.0
    steps = np.mod(sign * (np.roll(phases, -1) - phases), 2 * math.pi)
    mean_step = float(np.angle(np.mean(np.exp(1j * steps)))) % (2 * math.pi)
    d = int(round(mean_step * n / (2 * math.pi))) % n
    dev = float(np.max(np.abs(wrap_angle(steps - 2 * math.pi * d / n))))
    return d, dev


def heading_spread(theta) -> float:
    """Max |theta_i - circular mean| [rad]."""
    theta = np.asarray(theta, float)
    mean = np.angle(np.mean(np.exp(1j * theta)))
    return float(np.max(np.abs(wrap_angle(theta - mean))))


def distances(xy) -> np.ndarray:
    """(n, n) distance matrix."""
    xy = np.asarray(xy, float)
    return np.linalg.norm(xy[:, None, :] - xy[None, :, :], axis=-1)


def min_distance(xy, edges=None) -> float:
    """Minimum distance over all pairs, or over the given edges (neighbours)."""
    dist = distances(xy)
    if edges is not None:
        return float(min(dist[i, j] for i, j in edges)) if len(edges) else math.inf
    n = len(dist)
    iu = np.triu_indices(n, 1)
    return float(dist[iu].min()) if n > 1 else math.inf


def potential(xy, edges, d0) -> float:
    """Total potential f = sum_i f_i, f_i = sum_{j in N_i} f_ij (eq. 20): each edge twice."""
    dist = distances(xy)
    return float(2.0 * sum(pair_potential(dist[i, j], d0) for i, j in edges))


def settling_time(t, ok) -> float | None:
    """Time of the last entry into a condition that holds to the end; None if it fails at the end."""
    t = np.asarray(t, float)
    ok = np.asarray(ok, bool)
    if len(ok) == 0 or not ok[-1]:
        return None
    bad = np.flatnonzero(~ok)
    return float(t[0] if len(bad) == 0 else t[bad[-1] + 1])


def first_hold(t, ok, hold_s: float) -> float | None:
    """Start of the first stretch over which a condition held for hold_s without a break (what
    criterion.stop_on_pass stops a run on); None if it never did."""
    t = np.asarray(t, float)
    ok = np.asarray(ok, bool)
    start = None
    for ti, good in zip(t.tolist(), ok.tolist()):
        if not good:
            start = None
            continue
        if start is None:
            start = ti
        if ti - start >= hold_s - 1e-9:
            return float(start)
    return None


def circle_ok(fit: CircleFit, center_tol, radius_tol, spacing_tol) -> bool:
    """The strict balanced-circle criterion: common centre, radius v/omega0, even spacing."""
    return fit.spread <= center_tol and fit.radius_error <= radius_tol and fit.spacing_error <= spacing_tol


def ring_series(xy, radius) -> dict[str, np.ndarray]:
    """A common circle of the positions alone (a law without omega0): the centre is the robots'
    mean, and each sample's radius (mean distance to it), radius error (against ``radius``, or
    that mean when radius is "any") and spacing error (phase gaps against 2 pi / n); xy (T, n, 2)."""
    xy = np.asarray(xy, float)
    T, n = xy.shape[:2]
    rel = xy - xy.mean(axis=1, keepdims=True)
    d = np.linalg.norm(rel, axis=-1)
    mean_d = d.mean(axis=1)
    target = mean_d if radius == "any" else np.full(T, float(radius))
    ph = np.sort(np.mod(np.arctan2(rel[..., 1], rel[..., 0]), 2 * math.pi), axis=1)
    gaps = np.diff(np.concatenate([ph, ph[:, :1] + 2 * math.pi], axis=1), axis=1)
    return {"centre_spread": np.zeros(T), "radius": mean_d, "radius_error": np.abs(d - target[:, None]).max(axis=1),
            "target_radius": target,
            "spacing_error": np.abs(gaps - 2 * math.pi / n).max(axis=1) if n > 1 else np.zeros(T)}


def series(xy, theta, speed, omega0, edges, d0, radius=None, ring=None) -> dict[str, np.ndarray]:
    """Every scalar metric at every sample, vectorised: xy (T, n, 2), theta (T, n).

    Keys: R, heading_spread, min_distance, min_neighbour_distance, potential and, for a
    circling formation (omega0 != 0), centre_spread, radius, radius_error, spacing_error and
    target_radius. The circle expected has radius v/|omega0| unless radius (a scalar or one
    per sample) says otherwise (under avoidance: fleet.control.equilibria). Equal to the
    per-instant functions above (tests/unit/test_metrics.py). ``ring`` (a radius, or "any"):
    the circle is judged on the positions alone (ring_series), for a law without omega0.
    """
    xy = np.asarray(xy, float)
    theta = np.asarray(theta, float)
    T, n = theta.shape
    z = np.exp(1j * theta)
    mean = z.mean(axis=1)
    out = {
        "R": np.abs(mean),
        "heading_spread": np.max(np.abs(wrap_angle(theta - np.angle(mean)[:, None])), axis=1),
    }
    dist = np.linalg.norm(xy[:, :, None, :] - xy[:, None, :, :], axis=-1)
    iu = np.triu_indices(n, 1)
    out["min_distance"] = dist[:, iu[0], iu[1]].min(axis=1) if n > 1 else np.full(T, math.inf)
    if len(edges):
        ei = np.asarray(edges)
        el = dist[:, ei[:, 0], ei[:, 1]]
        out["min_neighbour_distance"] = el.min(axis=1)
        out["potential"] = 2.0 * pair_potential(el, d0).sum(axis=1)
    else:
        out["min_neighbour_distance"] = np.full(T, math.inf)
        out["potential"] = np.zeros(T)
    if ring is not None:
        out.update(ring_series(xy, ring))
    elif omega0:
        target = np.broadcast_to(np.asarray(speed / abs(omega0) if radius is None else radius, float), (T,))
        # each robot's centre of rotation if it turns on the target circle (Fig. 2)
        c = xy + (math.copysign(1.0, omega0) * target)[:, None, None] * perp(unit(theta))
        centre = c.mean(axis=1, keepdims=True)
        rel = xy - centre
        d = np.linalg.norm(rel, axis=-1)
        ph = np.sort(np.mod(np.arctan2(rel[..., 1], rel[..., 0]), 2 * math.pi), axis=1)
        gaps = np.diff(np.concatenate([ph, ph[:, :1] + 2 * math.pi], axis=1), axis=1)
        out.update(
            centre_spread=np.linalg.norm(c - centre, axis=-1).max(axis=1),
            radius=d.mean(axis=1),
            radius_error=np.abs(d - target[:, None]).max(axis=1),
            target_radius=np.array(target),
            spacing_error=np.abs(gaps - 2 * math.pi / n).max(axis=1) if n > 1 else np.zeros(T),
        )
    return out


def snapshot(xy, theta, speed, omega0, edges, d0) -> dict:
    """All scalar metrics of one instant, as plain floats (JSON-ready)."""
    s = series(np.asarray(xy, float)[None], np.asarray(theta, float)[None], speed, omega0, edges, d0)
    return {k: float(v[0]) for k, v in s.items()}
