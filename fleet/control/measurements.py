"""Visual measurements of neighbour j as seen by robot i, computed exactly from states.

Conventions (pinned by tests/unit/test_measurements.py):
- bearing (eq. 9, corrected direction): beta_ij = atan2(y_j - y_i, x_j - x_i) - theta_i, the
  angle from i's heading to the ray from i to j, wrapped to [-pi, pi). Eq. (9) as printed
  uses y_i - y_j, x_i - x_j (the ray from j to i); with that, every gain sign flips.
- optical flow (eq. 10): d(beta_ij)/dt of the body-frame bearing, so it includes -omega_i.
- loom (eq. 11): 1/tau_ij = (dl_ij/dt) / l_ij, positive when i and j separate.

The agents' estimators (agents/estimator.py) estimate the same quantities from sampled
positions; these exact forms are their reference.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from fleet.control.geometry import unit, wrap_angle


class Visual(NamedTuple):
    """Per-pair measurements; arrays of matching shape (n, n) or (k,) for one robot."""

    range: np.ndarray  # l_ij [m]
    bearing: np.ndarray  # beta_ij [rad]
    flow: np.ndarray  # d beta_ij / dt [rad/s]
    loom: np.ndarray  # 1/tau_ij [1/s]


def relative(xy_i, theta_i, v_i, omega_i, xy_j, v_j, theta_j, rates: bool = True):
    """Exact measurements of j from i for broadcastable arrays (positions on the last axis).

    xy_*: (..., 2) [m]; theta_*: [rad]; v_*: [m/s]; omega_i: [rad/s]. With ``rates`` False the
    flow and loom are not computed (None): the bearing-only laws do not need them.
    """
    xy_i = np.asarray(xy_i, float)
    xy_j = np.asarray(xy_j, float)
    r = xy_j - xy_i
    rx, ry = r[..., 0], r[..., 1]
    l2 = rx * rx + ry * ry
    rng = np.sqrt(l2)
    bearing = wrap_angle(np.arctan2(ry, rx) - theta_i)
    if not rates:
        return Visual(rng, bearing, None, None)
    rdot = np.asarray(v_j, float)[..., None] * unit(theta_j) - np.asarray(v_i, float)[..., None] * unit(theta_i)
    with np.errstate(divide="ignore", invalid="ignore"):
        world_rate = (rx * rdot[..., 1] - ry * rdot[..., 0]) / l2
        loom = (rx * rdot[..., 0] + ry * rdot[..., 1]) / l2
    flow = world_rate - np.asarray(omega_i, float)
    return Visual(rng, bearing, flow, loom)


class Offsets(NamedTuple):
    """Relative positions of every pair, (..., n, n): r_ij = p_j - p_i and l_ij = |r_ij|, with
    l_ii = 1 (not 0) so that weights / l stays finite on the diagonal (its weight is 0)."""

    rx: np.ndarray
    ry: np.ndarray
    dist: np.ndarray


def offsets(xy) -> Offsets:
    """Offsets of all pairs from positions (..., n, 2): no angles, a few passes over n x n.

    The position form of the avoidance term (fleet.control.laws.avoidance_xy) uses them: the
    sine of a bearing is <r_ij, v_i_perp> / l_ij, so fleet.sim needs no arctan2, wrap or sine
    per pair for it.
    """
    xy = np.asarray(xy, float)
    x, y = xy[..., 0], xy[..., 1]
    rx = x[..., None, :] - x[..., :, None]
    ry = y[..., None, :] - y[..., :, None]
    dist = rx * rx
    dist += ry * ry
    np.sqrt(dist, out=dist)
    n = xy.shape[-2]
    dist.reshape(*dist.shape[:-2], n * n)[..., :: n + 1] = 1.0  # the diagonal (dist is a fresh C array)
    return Offsets(rx, ry, dist)


def pair_bearings(xy, theta, ranges: bool = False) -> tuple[np.ndarray, np.ndarray | None]:
    """(bearing, range or None) of every pair (..., n, n), entry [..., i, j] = j seen by i,
    diagonal NaN: the values of all_pairs(...).bearing and .range bit for bit (the same
    operations on the same operands), in a few in-place passes (fleet sim's bearing-only laws:
    2-3x less time than all_pairs at n = 50)."""
    xy = np.asarray(xy, float)
    theta = np.asarray(theta, float)
    x, y = xy[..., 0], xy[..., 1]
    rx = x[..., None, :] - x[..., :, None]
    ry = y[..., None, :] - y[..., :, None]
    bearing = np.arctan2(ry, rx)
    bearing -= theta[..., :, None]
    bearing += np.pi  # wrap_angle, in place: (a + pi) % 2 pi - pi
    bearing %= 2.0 * np.pi
    bearing -= np.pi
    n = theta.shape[-1]
    bearing.reshape(*bearing.shape[:-2], n * n)[..., :: n + 1] = np.nan
    rng = None
    if ranges:
        rng = rx * rx + ry * ry
        np.sqrt(rng, out=rng)
        rng.reshape(*rng.shape[:-2], n * n)[..., :: n + 1] = np.nan
    return bearing, rng


def all_pairs(xy, theta, v, omega, rates: bool = True) -> Visual:
    """Exact (..., n, n) measurement matrices, entry [..., i, j] = j seen by i; diagonal NaN.

    xy (..., n, 2), theta (..., n): any leading axes are a batch (fleet.sim runs many
    experiments at once)."""
    xy = np.asarray(xy, float)
    theta = np.asarray(theta, float)
    v = np.broadcast_to(np.asarray(v, float), theta.shape)
    omega = np.broadcast_to(np.asarray(omega, float), theta.shape)
    with np.errstate(divide="ignore", invalid="ignore"):
        vis = relative(xy[..., :, None, :], theta[..., :, None], v[..., :, None], omega[..., :, None],
                       xy[..., None, :, :], v[..., None, :], theta[..., None, :], rates)
    eye = np.eye(theta.shape[-1], dtype=bool)
    return Visual(*(None if a is None else np.where(eye, np.nan, a) for a in vis))
