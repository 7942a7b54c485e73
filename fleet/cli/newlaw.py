"""fleet new law NAME: a custom law to start from, an experiment that runs it, and its test.

NAME.py is law (19) written as a custom law, documented (the contract: docs/laws.md);
NAME.yaml runs it on Fig. 8's five robots; test_NAME.py checks it with fleet's pytest plugin
(fleet.testing) in fleet sim and as a networked lockstep run. Existing files are never
overwritten.
"""

from __future__ import annotations

from pathlib import Path

from fleet.errors import ConfigError

LAW = '''"""{name}: a custom control law for fleet (docs/laws.md has the contract).

fleet calls ``omega(m, **params)`` every tick, with ``params`` from the experiment's
``law.params``. It starts as the paper's law (19),

    omega_i = omega0 - kappa * sum_j cos(beta_ij),

which drives the robots onto one circle of radius speed / |omega0|, evenly spaced. Change it
into your own.

``m`` holds what the robot's camera gives, with the neighbours on the LAST axis:

    m.bearing   beta_ij [rad], from the robot's heading to neighbour j, counter-clockwise, [-pi, pi)
    m.range     l_ij [m]
    m.flow      d beta_ij / dt [rad/s] and
    m.loom      (dl_ij / dt) / l_ij [1/s]: NaN unless the experiment sets law.rates: true
                (and NaN for a neighbour whose track is not fitted yet)
    m.weights   1 for a neighbour now, 0 otherwise: never read an entry of weight 0 (it may be NaN)
    m.speed     the robot's speed v [m/s];  m.omega_self: its own last turn rate [rad/s];  m.t [s]

One robot's agent passes (k,) arrays for its k neighbours; fleet sim passes (n, n) for all
robots at once (row i: robot i). Sum over axis=-1 and the same code serves both. Return
omega, one per robot (a float for one robot, (n,) for all), or a pair (v, omega). fleet
saturates it to the robot's limits and passes it through the safety filter. A call that raises
or returns NaN stops that robot for the tick, and fails the run naming it.
"""

import numpy as np


def omega(m, kappa, omega0):
    """kappa [rad/s]: the gain, with the sign of omega0; omega0 [rad/s]: the circling rate."""
    w = m.weights
    return omega0 - kappa * np.sum(np.where(w != 0, w * np.cos(m.bearing), 0.0), axis=-1)
'''

EXPERIMENT = '''# {name}.py on five robots (fleet run {name}.yaml; fleet sim {name}.yaml).
name: {name}
description: "the custom law {name}.py (law (19) to start with): five robots, complete graph"
seed: 1
duration_s: 150.0
robots:
  count: 5
  speed: 0.2                 # [m/s]
  omega_max: 1.5             # [rad/s]
  radius: 0.15               # [m] bodies: two robots touch closer than 0.30 m
  random: {{area: [-1.0, 1.0, -1.0, 1.0], min_separation: 0.3}}
topology: complete           # complete | ring | path | star | cycle | {{edges: [[r1, r2], ...], directed: true}}
law:
  name: custom
  function: {name}:omega     # {name}.py beside this file
  params: {{kappa: 0.05, omega0: 0.2}}   # keyword arguments of omega(m, ...)
  rates: false               # true: m.flow and m.loom are estimated
safety:
  enabled: true              # the barrier filter under the law: no contact
  orbit: 1.0                 # the circle the law keeps each robot on [m], by which the filter prices a turn
criterion:
  kind: circle
  radius: 1.0                # the robots' positions on one circle of 1 m, evenly spaced (any: whatever radius)
  hold_s: 5.0
clock:
  mode: lockstep             # deterministic; realtime: on the wall clock
noise:                       # the paper's tracker (white camera noise); delete for fleet's realistic default
  camera: {{bias_xy: 0.0, bias_theta_deg: 0.0, correlated_xy: 0.0, correlated_theta_deg: 0.0, lost_rate_hz: 0.0}}
  odometry: {{slip_rate_hz: 0.0}}
'''

TEST = '''"""Tests of {name}.py with fleet's pytest plugin (fixtures fleet_sim, fleet_run, fleet_ros2).

Run them with plain pytest: pytest test_{name}.py
"""

from pathlib import Path

import numpy as np

HERE = Path(__file__).parent
CONFIG = HERE / "{name}.yaml"


def test_{ident}_forms_the_circle_in_fleet_sim(fleet_sim):
    out = fleet_sim(CONFIG)
    assert out.passed, out.failures
    radius = np.linalg.norm(out.xy[-1] - out.xy[-1].mean(axis=0), axis=1)
    assert np.all(np.abs(radius - 1.0) < 0.05)


def test_{ident}_forms_it_over_the_network(fleet_run):
    # router, tracker, one agent process per robot, in lockstep; stopped once the criterion has held
    out = fleet_run(CONFIG, sets={{"criterion.stop_on_pass": True}})
    assert out.passed, out.console[-2000:]
    assert out.xy.shape[1:] == (5, 2)


def test_{ident}_turns_towards_a_neighbour_ahead_on_the_left():
    # the law alone, on one robot's measurements: a neighbour 90 deg to the left
    from types import SimpleNamespace

    from {name} import omega

    m = SimpleNamespace(bearing=np.array([np.pi / 2]), range=np.array([1.0]), flow=np.array([np.nan]),
                        loom=np.array([np.nan]), weights=np.ones(1), speed=0.2, omega_self=0.0, t=0.0)
    assert omega(m, kappa=0.05, omega0=0.2) == 0.2 - 0.05 * np.cos(np.pi / 2)
'''


def write(name: str, folder: Path) -> list[Path]:
    """NAME.py, NAME.yaml and test_NAME.py in folder; ConfigError if NAME is not a module name
    or a file is there already (nothing is written then)."""
    if not name.isidentifier() or name.startswith("test_"):
        raise ConfigError(f"fleet new law: {name!r} must be a Python module name (letters, digits, _; "
                          f"not starting with a digit or test_)")
    folder = Path(folder)
    files = {folder / f"{name}.py": LAW.format(name=name),
             folder / f"{name}.yaml": EXPERIMENT.format(name=name),
             folder / f"test_{name}.py": TEST.format(name=name, ident=name.lower())}
    there = [str(p) for p in files if p.exists()]
    if there:
        raise ConfigError(f"fleet new law: already there: {', '.join(there)}; nothing written")
    folder.mkdir(parents=True, exist_ok=True)
    for p, text in files.items():
        p.write_text(text)
    return list(files)
