"""The law table (fleet.control.lawbook): every name the config takes has an entry, a law no
robot can run says why, and an agent's evaluation of a law is fleet sim's for that robot."""

import numpy as np
import pytest

from fleet.config import LAWS, SIM_ONLY_LAWS, Law
from fleet.control import lawbook
from fleet.control.measurements import all_pairs, pair_bearings


def test_every_configurable_law_has_an_entry_and_the_sim_only_ones_say_why():
    assert set(lawbook.TABLE) == set(LAWS) | {"custom"}
    for name, spec in lawbook.BUILT_IN.items():
        assert spec.equation.startswith("(") and spec.family in ("parallel", "circular")
        # a robot runs exactly the laws it can measure for: no heading of another robot
        assert (spec.one_robot is None) == (spec.sees == "headings") == (name in SIM_ONLY_LAWS)
        assert spec.rates == (spec.sees == "vision")


@pytest.mark.parametrize("law", [
    {"name": "circular-vision", "kappa": 0.1, "omega0": 0.3},
    {"name": "circular-vision", "kappa": -0.1, "omega0": -0.3},
    {"name": "parallel-vision", "kappa": -1.0},
    {"name": "parallel-vision", "kappa": -1.0, "form": "printed"},
])
def test_one_robot_is_fleet_sims_row_for_that_robot(law):
    cfg = Law(**law)
    rng = np.random.default_rng(7)
    n = 6
    xy, theta = rng.uniform(-2, 2, (n, 2)), rng.uniform(-np.pi, np.pi, n)
    omega_now = rng.uniform(-0.5, 0.5, n)
    adjacency = 1.0 - np.eye(n)

    class P:  # the gains fleet sim's Params carry for one experiment
        kappa, omega0, form, singular_eps, omega_max, speed = (cfg.kappa, cfg.omega0, cfg.form, cfg.singular_eps,
                                                                1.5, 0.2)

    spec = lawbook.spec(cfg.name)
    scene = lawbook.Scene(P, adjacency, theta, omega_now, lambda rates: all_pairs(xy, theta, 0.2, omega_now, rates),
                          lambda: pair_bearings(xy, theta)[0])
    om_all, _ = spec.all_robots(scene)
    vis = all_pairs(xy, theta, 0.2, omega_now, rates=True)
    for i in range(n):
        others = [j for j in range(n) if j != i]
        m = (vis.bearing[i, others], vis.range[i, others], vis.flow[i, others], vis.loom[i, others], np.ones(n - 1))
        om_one, _ = spec.one_robot(cfg, m, omega_now[i], 1.5)
        assert om_one == pytest.approx(om_all[i], rel=1e-12, abs=1e-12)


def test_a_vision_law_without_flow_says_so_instead_of_turning():
    spec = lawbook.spec("parallel-vision")
    nan = np.full(3, np.nan)
    got = spec.one_robot(Law(name="parallel-vision", kappa=-1.0), (np.zeros(3), np.ones(3), nan, nan, np.ones(3)),
                         0.0, 1.5)
    assert got == "no flow yet"
