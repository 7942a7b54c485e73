"""A law that sets v as well as omega: law (19) for the turn, and a speed that keeps the
time to collision with any robot ahead above a horizon.

Time to collision is what a camera gives without a range sensor: tau_ij = -1 / loom_ij for a
neighbour that looms (loom < 0: it comes closer; paper eq. (11)). Among the neighbours within
``cone_deg`` of the heading, the most imminent one sets v = speed * min(1, tau / horizon): a
robot slows as it closes on one ahead, and drives at full speed otherwise. It reads loom, so
the experiment sets ``law.rates: true``; before a track is fitted loom is NaN (no information:
full speed).
"""

import numpy as np


def command(m, kappa, omega0, horizon=4.0, cone_deg=30.0):
    """(v, omega): omega of (19) (kappa, omega0 [rad/s]); v [m/s] from the time to collision
    with the robots ahead: horizon [s], cone_deg [deg] either side of the heading."""
    near = m.weights != 0
    omega = omega0 - kappa * np.sum(np.where(near, m.weights * np.cos(m.bearing), 0.0), axis=-1)
    ahead = near & (np.abs(np.where(near, m.bearing, np.pi)) < np.radians(cone_deg)) & np.isfinite(m.loom)
    closing = np.max(np.where(ahead, -m.loom, 0.0), axis=-1, initial=0.0)  # 1 / tau of the most imminent [1/s]
    with np.errstate(divide="ignore"):
        v = m.speed * np.where(closing > 0, np.minimum(1.0, 1.0 / (np.maximum(closing, 1e-12) * horizon)), 1.0)
    return v, omega
