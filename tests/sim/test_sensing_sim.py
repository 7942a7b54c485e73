"""fleet sim on sensing graphs: the same model as the tracker's, batched, and what it shows."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from fleet.analysis.summary import evaluate
from fleet.config_io import load_experiment, parse_experiment, with_overrides
from fleet.sim import formation_omega, simulate, simulate_batch
from tests.conftest import experiment

ROOT = Path(__file__).resolve().parents[2]

SENSING = ROOT / "configs" / "sensing"


def test_sensing_without_limits_is_the_fixed_graph_bit_for_bit():
    for topology in ("complete", "ring"):
        fixed = simulate(parse_experiment(experiment(duration_s=10.0, topology=topology)))
        seeing = simulate(parse_experiment(experiment(duration_s=10.0, topology=topology, sensing={})))
        assert np.array_equal(fixed.xy, seeing.xy) and np.array_equal(fixed.theta, seeing.theta)
        assert seeing.counts["sensing_switches"] == 0 and seeing.counts["sensing_alone"] == 0


@pytest.mark.parametrize("sensing", [{"fov_deg": 120}, {"range": 1.0, "occlusion": True}])
def test_a_batch_over_fields_of_view_and_ranges_equals_each_alone(sensing):
    exps = [parse_experiment(experiment(seed=s, duration_s=8.0, integrator="zoh", sensing=sensing)) for s in range(2)]
    key = next(iter(sensing))
    exps += [with_overrides(exps[0], "x", sensing={**sensing, key: sensing[key] * f}) for f in (0.5, 1.5)]
    for e, b in zip(exps, simulate_batch(exps)):
        a = simulate(e)
        assert np.max(np.abs(a.xy - b.xy)) <= 1e-12 and a.counts == b.counts


def test_a_robot_that_sees_nobody_runs_the_free_motion():
    # three robots far apart, each looking away from the others: (19) gives omega0, (18) 0
    exp = parse_experiment(experiment(robots={"count": 3}, sensing={"fov_deg": 30}))
    xy = np.array([[0.0, 0.0], [5.0, 0.0], [0.0, 5.0]])
    theta = np.array([math.pi, 0.0, math.pi / 2])  # each faces away from the rest
    out = formation_omega(exp, exp.graph().adjacency(), xy, theta, np.zeros(3))
    assert np.array_equal(out.omega, np.full(3, exp.law.omega0))
    seen = formation_omega(exp, exp.graph().adjacency(), xy, np.array([0.0, math.pi, 0.0]), np.zeros(3))
    assert seen.omega[0] != exp.law.omega0  # facing each other, 0 and 1 see each other


def _outcomes(name: str, seeds=range(10)):
    base = load_experiment(SENSING / name)
    res = simulate_batch([with_overrides(base, "x", seed=s) for s in seeds])
    return [evaluate(r.exp, r.t, r.xy, r.theta) for r in res], res


def test_fig8_with_a_120_degree_camera_balances_the_phases_but_forms_no_common_circle():
    """docs/sensing.md: every seed reaches |p| < 0.05 (loose), none the circle (strict)."""
    ev, _ = _outcomes("fig08_fov120.yaml")
    assert all(e["settling_time_loose"] is not None for e in ev)
    assert not any(e["passed"] for e in ev)
    assert min(e["final"]["centre_spread"] for e in ev) > 0.2  # the centres stay apart


def test_fig8_with_proximity_sensing_loses_the_formation():
    ev, res = _outcomes("fig08_proximity.yaml")
    assert not any(e["passed"] for e in ev)
    assert sum(e["settling_time_loose"] is not None for e in ev) <= 2
    assert all(r.counts["sensing_switches"] > 0 for r in res)


@pytest.mark.slow
def test_law_18_with_proximity_sensing_splits_into_groups_that_part():
    """docs/sensing.md: the paper's Fig. 12 aligns from every seed; within 1 m the graph splits
    and most seeds end as groups with different headings, driving apart."""
    ev, res = _outcomes("fig12_proximity.yaml")
    fixed, _ = _outcomes("../paper/fig12_parallel_vision.yaml")
    assert all(e["passed"] for e in fixed)
    assert sum(e["passed"] for e in ev) <= 5
    seed1 = next(r for r in res if r.exp.seed == 1)
    e1 = evaluate(seed1.exp, seed1.t, seed1.xy, seed1.theta)
    assert not e1["passed"] and math.degrees(e1["final"]["heading_spread"]) > 10
    from fleet.control.graph import Graph
    from fleet.control.sensing import edge_list, seen_by

    a = seen_by(seed1.exp.sensing, seed1.exp.graph().adjacency(), seed1.xy[-1], seed1.theta[-1])
    assert np.all(a.sum(axis=1) > 0)  # at the end nobody is alone: groups, not loners ...
    assert not Graph(5, tuple((i, j) for i, j in edge_list(a) if i < j)).is_connected()  # ... and apart
