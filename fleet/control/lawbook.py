"""The control laws by name: one table of the paper's laws and of a researcher's own (pure).

Each entry says what the law is (its equation, its family: parallel or circular), what it is
computed from (neighbour headings, which no robot measures, so fleet sim only; bearings; or
bearings with optical flow and loom), and how to evaluate it for all robots at once (fleet
sim: ``all_robots``) and for one robot from its own measurements (an agent: ``one_robot``).
fleet sim, the agents and the config's checks read this table; nothing else chooses a law
by its name. ``custom`` is the table's entry for a law of one's own (fleet.control.custom):
its callable comes from ``law.function``, not from here.

``all_robots(scene)`` returns (omega (..., n), singular (..., n) bool); the scene gives the
state and the pairwise measurements as the law asks for them. ``one_robot(law, m, omega_self,
omega_max)`` returns (omega, singular) or a reason the law has no answer yet (a str: the
agent drives straight on), from m = (bearing, range, flow, loom, weights) over its k
neighbours (arrays; flow and loom may be sequences, made arrays by the laws that read them).
"""

from __future__ import annotations

from typing import Callable, NamedTuple

import numpy as np

from fleet.control import laws


class Scene(NamedTuple):
    """What fleet sim evaluates a law on, for every robot (arrays over (..., n) robots)."""

    params: object  # fleet.sim.Params: the gains, speeds and form of the batch
    adjacency: np.ndarray  # (..., n, n)
    theta: np.ndarray  # (..., n)
    omega_now: np.ndarray  # the turn rate each robot executes (it enters the optical flow)
    vision: Callable  # vision(rates) -> fleet.control.measurements.Pairwise of the state
    bearings: Callable  # bearings() -> (..., n, n) bearing of j from i (law (19)'s arithmetic)


class LawSpec(NamedTuple):
    name: str
    equation: str  # in the paper
    family: str  # "parallel" (kappa < 0) or "circular" (kappa > 0, omega0 != 0)
    sees: str  # "headings" (no robot measures them: fleet sim only), "bearings", "vision" (+ flow, loom), "own"
    sim_only: str | None  # why no robot can run it, or None
    all_robots: Callable | None  # fleet sim: Scene -> (omega, singular); None: the custom law's own path
    one_robot: Callable | None  # an agent: (law, m, omega_self, omega_max) -> (omega, singular) | str

    @property
    def rates(self) -> bool:
        """Does it read optical flow and loom (a custom law says so itself: ``law.rates``)?"""
        return self.sees == "vision"


def _none(theta) -> np.ndarray:
    return np.zeros(np.shape(theta), bool)


def _parallel_heading(s: Scene):
    return laws.parallel_heading(s.theta, s.adjacency, s.params.kappa), _none(s.theta)


def _parallel_normalized(s: Scene):
    return laws.parallel_normalized(s.theta, s.vision(False).range, s.adjacency, s.params.kappa), _none(s.theta)


def _parallel_vision(s: Scene):
    p, vis = s.params, s.vision(True)
    if p.form == "printed":
        out = laws.parallel_vision_printed(vis.bearing, vis.flow, vis.loom, s.adjacency, p.kappa, p.omega_max,
                                           p.singular_eps)
        return out.omega, out.singular
    return laws.parallel_vision(vis.bearing, vis.flow, vis.loom, s.adjacency, p.kappa, s.omega_now), _none(s.theta)


def _circular_heading(s: Scene):
    return laws.circular_heading(s.theta, s.adjacency, s.params.kappa, s.params.omega0), _none(s.theta)


def _circular_vision(s: Scene):  # on the bearings, as the agents (and a custom (19)) evaluate it
    return laws.circular_vision(s.bearings(), s.adjacency, s.params.kappa, s.params.omega0), _none(s.theta)


def _one_parallel_vision(law, m, omega_self: float, omega_max: float):
    bearing, _rng, flow, loom, w = m
    flow, loom = np.asarray(flow, float), np.asarray(loom, float)
    known = np.isfinite(flow) & np.isfinite(loom)
    if not known.any():
        return "no flow yet"
    beta, flow, loom, w = bearing[known], flow[known], loom[known], w[known]
    if law.form == "printed":
        out = laws.parallel_vision_printed(beta, flow, loom, w, law.kappa, omega_max, law.singular_eps)
        return out.omega, bool(out.singular)
    return laws.parallel_vision(beta, flow, loom, w, law.kappa, omega_self), False


def _one_circular_vision(law, m, omega_self: float, omega_max: float):
    return laws.circular_vision(m[0], m[4], law.kappa, law.omega0), False


_HEADINGS = "needs the neighbours' headings, which no robot measures"
BUILT_IN = {s.name: s for s in (
    LawSpec("parallel-heading", "(4)", "parallel", "headings", f"(4) {_HEADINGS}", _parallel_heading, None),
    LawSpec("parallel-normalized", "(12)", "parallel", "headings", f"(12) {_HEADINGS}", _parallel_normalized,
            None),
    LawSpec("parallel-vision", "(18)", "parallel", "vision", None, _parallel_vision, _one_parallel_vision),
    LawSpec("circular-heading", "(6)", "circular", "headings",
            "(6) needs the shape variables (neighbours' headings), which no robot measures", _circular_heading, None),
    LawSpec("circular-vision", "(19)", "circular", "bearings", None, _circular_vision, _one_circular_vision),
)}
CUSTOM = LawSpec("custom", "", "custom", "own", None, None, None)
TABLE = {**BUILT_IN, CUSTOM.name: CUSTOM}


def spec(name: str) -> LawSpec:
    """The table's entry for a law name (the config allows no other)."""
    return TABLE[name]
