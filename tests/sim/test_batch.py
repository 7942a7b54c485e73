"""fleet sim over a batch of experiments: each result is what the experiment gives alone."""

from __future__ import annotations

import numpy as np
import pytest

from fleet.config_io import parse_experiment
from fleet.sim import simulate, simulate_batch
from tests.conftest import experiment

HALF = {"area": [-1, 1, -1, 1], "min_separation": 0.3, "heading": [-1.5, 1.5]}


@pytest.mark.parametrize("over", [
    {},  # (19), complete graph, rk4
    {"integrator": "zoh", "topology": "ring", "avoidance": {"enabled": True, "kappa_p": 0.05, "d0": 0.8}},
    {"law": {"name": "parallel-vision", "kappa": -0.3, "form": "printed"}, "robots": {"count": 5, "random": HALF}},
    {"law": {"name": "parallel-heading", "kappa": -0.5}, "robots": {"count": 5, "random": HALF}},
    {"law": {"name": "circular-heading", "kappa": 0.1, "omega0": 0.2}},
])
def test_a_batch_equals_each_experiment_alone(over):
    # seeds, gains, speed and turn limits differ across the batch; the structure is shared
    exps = [parse_experiment(experiment(seed=s, duration_s=8.0, **over)) for s in range(3)]
    exps.append(exps[0].model_copy(update={"robots": exps[0].robots.model_copy(update={"speed": 0.15,
                                                                                       "omega_max": 0.4})}))
    law = exps[1].law
    exps[1] = exps[1].model_copy(update={"law": law.model_copy(update={"kappa": 2 * law.kappa})})
    for e, b in zip(exps, simulate_batch(exps)):
        a = simulate(e)
        assert np.max(np.abs(a.xy - b.xy)) <= 1e-12 and np.max(np.abs(a.theta - b.theta)) <= 1e-12
        assert np.max(np.abs(a.omega - b.omega)) <= 1e-12 and a.counts == b.counts


def test_a_batch_refuses_experiments_of_different_structure():
    a = parse_experiment(experiment(duration_s=2.0))
    b = parse_experiment(experiment(duration_s=2.0, topology="ring"))
    with pytest.raises(ValueError, match="must share"):
        simulate_batch([a, b])
