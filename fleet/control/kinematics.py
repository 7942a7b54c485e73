"""Unicycle kinematics, eq. (8) with speed v: x' = v cos theta, y' = v sin theta, theta' = omega.

Pure, vectorised over robots. Units: m, s, rad.
"""

from __future__ import annotations

import numpy as np


def arc_step(x, y, theta, v, omega, dt):
    """Exact integration over dt [s] with v [m/s] and omega [rad/s] held constant.

    Straight line when |omega| dt is tiny (the arc formula's limit), so no division by zero.
    """
    x, y, theta = np.asarray(x, float), np.asarray(y, float), np.asarray(theta, float)  # (no generator: 4 times a substep)
    v, omega = np.asarray(v, float), np.asarray(omega, float)
    dth = omega * dt
    small = np.abs(dth) < 1e-9
    straight = np.count_nonzero(small)  # (not small.any(): 1.5 us against 0.3, twice a substep)
    if not straight:  # every robot on an arc: the general branch alone (the same floats, half the calls)
        turned = theta + dth
        return (x + v / omega * (np.sin(turned) - np.sin(theta)),
                y + -v / omega * (np.cos(turned) - np.cos(theta)), turned)
    if straight == small.size:  # every robot straight (at rest, or no turn commanded)
        vdt = v * dt
        return x + vdt * np.cos(theta), y + vdt * np.sin(theta), theta + dth
    safe = np.where(small, 1.0, omega)
    sin_term = np.where(small, v * dt * np.cos(theta), v / safe * (np.sin(theta + dth) - np.sin(theta)))
    cos_term = np.where(small, v * dt * np.sin(theta), -v / safe * (np.cos(theta + dth) - np.cos(theta)))
    return x + sin_term, y + cos_term, theta + dth


def rk4_step(deriv, state, t, dt):
    """One classical Runge-Kutta step of state' = deriv(t, state)."""
    k1 = deriv(t, state)
    k2 = deriv(t + dt / 2, state + dt / 2 * k1)
    k3 = deriv(t + dt / 2, state + dt / 2 * k2)
    k4 = deriv(t + dt, state + dt * k3)
    return state + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
