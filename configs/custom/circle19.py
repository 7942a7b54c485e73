"""Law (19) of the paper written as a custom law: omega_i = omega0 - kappa sum_j cos(beta_ij).

It gives fleet's built-in ``circular-vision`` bit for bit (the same arithmetic on the same
measurements), in fleet sim and in a lockstep fleet run: a template to start one's own from.
"""

import numpy as np


def omega(m, kappa, omega0):
    """kappa [rad/s] with the sign of omega0 (> 0: counter-clockwise); omega0 [rad/s]: the
    circle's rate, radius v / |omega0|. The sum runs over the neighbours (weight != 0) only."""
    w = m.weights
    return omega0 - kappa * np.sum(np.where(w != 0, w * np.cos(m.bearing), 0.0), axis=-1)
