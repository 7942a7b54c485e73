"""The paper's control laws, one function per equation (pure numpy).

Every function sums over the last axis, the neighbours: pass (k,) arrays for one robot with
k neighbours, or (n, n) matrices with an adjacency ``weights`` matrix for all robots at once
(entries with weight 0 are ignored even if NaN), or (..., n, n) for a batch of experiments
(gains then broadcast as (..., 1)). Gains carry the paper's signs: kappa < 0 for
the parallel laws (4), (12), (18); kappa > 0 for the circular laws (6), (19); kappa_p > 0.
Speeds are not unit here: with robot speed v, law (18) with gain kappa equals law (12) with
gain kappa * v (see parallel_vision_printed).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from fleet.control.geometry import unit, perp


def _wsum(values, weights):
    """Sum over the last axis with weights, treating weight-0 entries as absent (even NaN)."""
    w = np.asarray(weights, float)
    vals = np.where(w != 0, values, 0.0)
    return np.sum(w * vals, axis=-1)


def parallel_heading(theta, weights, kappa):
    """Eq. (4), Kuramoto: omega_i = kappa * sum_j a_ij sin(theta_i - theta_j), kappa < 0.

    theta: (n,) headings [rad]; weights: (n, n) adjacency.
    """
    theta = np.asarray(theta, float)
    return kappa * _wsum(np.sin(theta[..., :, None] - theta[..., None, :]), weights)


def parallel_normalized(theta, ranges, weights, kappa):
    """Eq. (12): omega_i = sum_j (kappa / l_ij) sin(theta_i - theta_j), kappa < 0.

    ranges: (n, n) distances l_ij [m].
    """
    theta = np.asarray(theta, float)
    return kappa * _wsum(np.sin(theta[..., :, None] - theta[..., None, :]) / ranges, weights)


def circular_heading(theta, weights, kappa, omega0):
    """Eq. (6) in the rotating frame: omega_i = omega0 + u_i, u_i = -kappa sum_j <v_i, q_ij>.

    z_i = -v_i_perp (the rotating-frame position, unit), q_ij = (z_j - z_i) / |z_j - z_i|.
    Pairs with equal headings have no q_ij and contribute nothing. kappa > 0.
    """
    theta = np.asarray(theta, float)
    vel = unit(theta)
    z = -perp(vel)
    zij = z[..., None, :, :] - z[..., :, None, :]
    norm = np.linalg.norm(zij, axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        dots = np.einsum("...ik,...ijk->...ij", vel, zij) / norm
    dots = np.where(norm > 1e-12, dots, 0.0)
    return omega0 - kappa * _wsum(dots, weights)


def circular_vision(bearing, weights, kappa, omega0):
    """Eq. (19): omega_i = omega0 - kappa * sum_j cos(beta_ij), kappa > 0. Bearing only."""
    return omega0 - kappa * _wsum(np.cos(bearing), weights)


def _body_sums(off, theta, pair_weights):
    """(q_x, q_y) with q_i = sum_j w_ij r_ij expressed in i's body frame (x along v_i)."""
    sx = np.einsum("...ij,...ij->...i", pair_weights, off.rx)
    sy = np.einsum("...ij,...ij->...i", pair_weights, off.ry)
    c, s = np.cos(theta), np.sin(theta)
    return c * sx + s * sy, c * sy - s * sx


def avoidance_xy(off, theta, weights, kappa_p, d0):
    """Eq. (22) with (21) from exact relative positions: sin(beta_ij) = <r_ij, v_i_perp> / l_ij,
    so alpha_i = kappa_p sum_j a_ij mu(l_ij) / l_ij <r_ij, v_i_perp>. d0 scalar or (..., 1, 1)."""
    _, qy = _body_sums(off, theta, weights * potential_gradient_norm(off.dist, d0) / off.dist)
    return kappa_p * qy


class Singular(NamedTuple):
    """A law value together with a flag saying its denominator vanished."""

    omega: np.ndarray
    singular: np.ndarray


def _m_y(bearing, flow, loom, weights):
    """(m_i)_y of eq. (16)-(17): sum_j (loom_ij sin beta_ij + flow_ij cos beta_ij)."""
    return _wsum(loom * np.sin(bearing) + flow * np.cos(bearing), weights)


def parallel_vision_printed(bearing, flow, loom, weights, kappa, omega_max, eps=1e-3):
    """Eq. (18) as printed, kappa < 0:

        omega_i = -kappa sum_j (sin(beta_ij)/tau_ij + flow_ij cos(beta_ij))
                  / (1 + kappa sum_j cos(beta_ij)).

    With speed v it equals (12) with gain kappa * v when the flow was measured while turning at
    that same omega. Where |denominator| < eps the value is replaced by +-omega_max (sign of
    the numerator, + when the numerator is 0) and flagged singular: never inf or NaN.
    """
    num = -kappa * _m_y(bearing, flow, loom, weights)
    den = 1.0 + kappa * _wsum(np.cos(bearing), weights)
    singular = np.abs(den) < eps
    safe_den = np.where(singular, 1.0, den)
    omega = np.where(singular, np.where(num < 0, -omega_max, omega_max), num / safe_den)
    return Singular(omega, singular)


def parallel_vision(bearing, flow, loom, weights, kappa, omega_self):
    """Eq. (18) without division: (17) solved with the robot's own measured turn rate.

    (17): (m_i)_y = -omega_i (q_i)_x - sum_j (v/l_ij) sin(theta_i - theta_j). The flow was
    measured while the robot turned at omega_self, so the heading sum is known, and
    omega_i = -kappa ((m_i)_y + omega_self (q_i)_x), kappa < 0; it equals (12) with gain
    kappa * v for any omega_self, with no singular case.
    """
    qx = _wsum(np.cos(bearing), weights)
    return -kappa * (_m_y(bearing, flow, loom, weights) + omega_self * qx)


def potential_gradient_norm(ranges, d0):
    """mu(l) of eq. (21) for f(l) = d0/l + log l: mu = 1/l - d0/l^2 (>0 beyond d0)."""
    ranges = np.asarray(ranges, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return 1.0 / ranges - d0 / ranges**2


def pair_potential(ranges, d0):
    """f_ij(l) = d0/l + log l (Sec. VIII); minimum at l = d0."""
    ranges = np.asarray(ranges, float)
    return d0 / ranges + np.log(ranges)


def avoidance(bearing, ranges, weights, kappa_p, d0):
    """Eq. (22) with (21): alpha_i = kappa_p sum_j mu(l_ij) <v_i_perp, q_ij>, kappa_p > 0.

    In i's body frame <v_i_perp, q_ij> = sin(beta_ij): turn towards a neighbour beyond d0,
    away from one closer than d0.
    """
    return kappa_p * _wsum(potential_gradient_norm(ranges, d0) * np.sin(bearing), weights)


def saturate(v, omega, v_max, omega_max):
    """Clip a command to the robot limits: 0 <= v <= v_max, |omega| <= omega_max."""
    return np.clip(v, 0.0, v_max), np.clip(omega, -omega_max, omega_max)
