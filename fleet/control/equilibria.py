"""Closed forms of the formations' equilibria (pure).

The balanced circle under (19) + (22) (law (24)). Robots evenly spaced on a circle of radius
R, all circling at speed v in the sense of omega0: in such a state the formation term of (19)
vanishes for every robot of a circulant graph (complete, ring: each robot sees the same
neighbour pattern, mirrored about its radius), so each turns at omega0 + alpha_i, where by
(21)-(22), with a neighbour j at angular separation delta_ij around the circle,

    l_ij = 2 R sin(delta_ij / 2),   <v_i_perp, q_ij> = sign(omega0) sin(delta_ij / 2),
    alpha_i = sign(omega0) kappa_p sum_j [ 1/(2R) - d0 / (4 R^2 sin(delta_ij / 2)) ].

Circling at radius R needs |omega_i| = v / R, so R solves

    |omega0| + kappa_p sum_j [ 1/(2R) - d0 / (4 R^2 s_j) ] = v / R,     s_j = sin(delta_ij / 2)
    <=>  4 |omega0| R^2 + (2 kappa_p m - 4 v) R - kappa_p d0 S = 0,      m = deg i, S = sum_j 1/s_j,

whose positive root is the radius the criterion must expect. R = v/|omega0| exactly when
d0 = d0* = 2 (v/|omega0|) m / S (the paper's configs use d0*: 1.454 m for Fig. 10's pentagon).
"""

from __future__ import annotations

import math

import numpy as np


def balanced_radius(speed: float, omega0: float, kappa_p: float, d0: float, sin_half) -> float | np.ndarray:
    """Radius [m] of the balanced circle under (24) for one robot whose neighbours sit at
    sin(delta_ij / 2) = sin_half[..., j] (the last axis runs over neighbours; any leading axes
    broadcast, e.g. over time)."""
    s = np.asarray(sin_half, float)
    return radius_from(s.shape[-1], np.sum(1.0 / s, axis=-1), speed, omega0, kappa_p, d0)


def radius_from(m, big_s, speed: float, omega0: float, kappa_p: float, d0: float):
    """The positive root of 4|omega0| R^2 + (2 kappa_p m - 4 v) R - kappa_p d0 S = 0 (m
    neighbours, S = sum_j 1/sin(delta_ij/2)); arrays broadcast (per robot, per sample)."""
    w = abs(omega0)
    b = 2.0 * kappa_p * np.asarray(m, float) - 4.0 * speed
    return (-b + np.sqrt(b * b + 16.0 * w * kappa_p * d0 * np.asarray(big_s, float))) / (8.0 * w)


def circulant_sin_half(n: int, steps) -> np.ndarray:
    """sin(delta/2) of neighbours k steps apart around an evenly spaced n-gon."""
    return np.sin(math.pi * np.asarray(steps, float) / n)


def complete_graph_radius(n: int, speed: float, omega0: float, kappa_p: float, d0: float) -> float:
    """The balanced n-gon's radius under (24) on the complete graph (every step 1..n-1)."""
    return float(balanced_radius(speed, omega0, kappa_p, d0, circulant_sin_half(n, range(1, n))))


def ring_radius(n: int, d: int, speed: float, omega0: float, kappa_p: float, d0: float) -> float:
    """The radius of the star polygon {n/d} on the ring under (24) (both neighbours d apart)."""
    return float(balanced_radius(speed, omega0, kappa_p, d0, circulant_sin_half(n, [d, d])))


def critical_d0(radius: float, sin_half) -> float:
    """d0* making a balanced circle of this radius an equilibrium of (24) with alpha = 0."""
    s = np.asarray(sin_half, float)
    return float(2.0 * radius * len(s) / np.sum(1.0 / s))
