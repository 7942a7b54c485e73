"""Angle and planar-vector helpers (SI units: m, rad)."""

from __future__ import annotations

import numpy as np


def wrap_angle(a):
    """Wrap an angle (scalar or array) to [-pi, pi)."""
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


def unit(theta):
    """Unit heading vector(s) [cos theta, sin theta] along the last axis."""
    theta = np.asarray(theta, dtype=float)
    return np.stack([np.cos(theta), np.sin(theta)], axis=-1)


def perp(vec):
    """Rotate 2-vectors by +90 degrees: v_perp = [-v_y, v_x] (paper Remark 1)."""
    vec = np.asarray(vec, dtype=float)
    return np.stack([-vec[..., 1], vec[..., 0]], axis=-1)
