"""Cyclic pursuit (Marshall, Broucke & Francis, IEEE TAC 49(11), 2004): omega_i = k * beta_i.

Each robot senses one robot, the next in a directed cycle (``topology: cycle``), and turns
towards it at a rate proportional to its bearing; all drive at the same constant speed v. At
the equilibrium every robot moves on one circle, the n robots a regular polygon {n/d} of
radius rho = v n / (k pi d) (docs/laws.md derives it); from a generic start the robots form
the ordinary polygon, d = 1.
"""

import numpy as np


def omega(m, k):
    """k [1/s] > 0: the pursuit gain. m.bearing's last axis holds the one robot pursued (the
    weight says which entries are neighbours: in fleet sim all n robots are on that axis)."""
    return k * np.sum(np.where(m.weights != 0, m.weights * m.bearing, 0.0), axis=-1)
