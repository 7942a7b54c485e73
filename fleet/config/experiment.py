"""The experiment: every section together, the rules that tie them, and its resolution."""

from __future__ import annotations

import math
from functools import cached_property
from typing import Literal

from pydantic import Field, field_validator, model_validator

from fleet.config.base import MAX_COORD, MAX_TICKS, Strict
from fleet.config.criterion import Criterion
from fleet.config.law import Avoidance, Law
from fleet.config.robots import RandomInit, Robots, draw_poses
from fleet.config.safety import Arena, Safety, check_arena
from fleet.config.topology import Sensing, Topology
from fleet.config.tracker import VIEW_ABOVE_DEGREE, Agent, Clock, Noise, Plots, Record, Tracker
from fleet.config.world import World
from fleet.control.graph import Graph, make_graph
from fleet.errors import ConfigError
from fleet.wire.keys import ID_PATTERN, is_id


class Experiment(Strict):
    name: str = Field(max_length=64, description=f"experiment name, {ID_PATTERN}; used in run ids")
    description: str = Field("", max_length=10_000, description="free text")
    seed: int = Field(0, ge=0, lt=2**63, description="seed of initial poses and noise")
    duration_s: float = Field(60.0, gt=0, le=1e6, description="simulated duration [s] (at most 1e6 s, 11.6 days)")
    dt_s: float = Field(0.05, gt=0, le=1.0, description="fleet sim step [s] (control at every step)")
    integrator: Literal["rk4", "zoh"] = Field(
        "rk4", description="fleet sim: rk4 = continuous law, RK4; zoh = law held over dt, exact arcs (as the tracker)"
    )
    robots: Robots
    topology: Topology = Topology()
    sensing: Sensing | None = Field(None, description="neighbours by sight, within the topology (default "
                                                      "complete): see Sensing; none: the fixed topology")
    law: Law
    avoidance: Avoidance = Avoidance()
    safety: Safety = Safety()
    arena: Arena | None = Field(None, description="the tracked area (a rectangle); none: unbounded")
    criterion: Criterion = Criterion()
    noise: Noise = Noise()
    clock: Clock = Clock()
    tracker: Tracker = Tracker()
    agent: Agent = Agent()
    record: Record = Record()
    plots: Plots = Plots()
    world: World = World()

    @field_validator("name")
    @classmethod
    def _name(cls, v):
        if not is_id(v):
            raise ValueError(f"name {v!r} must match {ID_PATTERN}")
        return v

    @model_validator(mode="after")
    def _bounded(self):
        for what, rate in (("tracker.pose_hz", self.tracker.pose_hz), ("dt_s", 1.0 / self.dt_s)):
            if self.duration_s * rate > MAX_TICKS:
                raise ValueError(f"duration_s x {what}: {self.duration_s:g} s at {rate:g} Hz is more than "
                                 f"{MAX_TICKS:,} steps")
        return self

    @model_validator(mode="after")
    def _world(self):
        if self.world.kind != "ros2":
            return self
        if self.clock.mode != "realtime":
            raise ValueError("world.kind ros2 runs on the wall clock: set clock.mode realtime (lockstep cannot "
                             "hold real robots between ticks)")
        if self.clock.time_scale != 1.0:
            raise ValueError(f"world.kind ros2: clock.time_scale must be 1 (real robots run in real time; "
                             f"got {self.clock.time_scale:g})")
        unknown = sorted(set(self.world.ros2.robots) - set(self.robots.id_list()))
        if unknown:
            raise ValueError(f"world.ros2.robots names unknown robots {unknown}")
        if (bad := self.world.ros2.bad_topic(self.robots.id_list())) is not None:
            raise ValueError(f"world.ros2: {bad}")
        return self

    @model_validator(mode="after")
    def _sensing_transport(self):
        if self.sensing is not None and self.tracker.transport == "keys":
            raise ValueError("sensing needs tracker.transport view or auto (a robot's neighbours change every "
                             "tick, which per-key access rules cannot follow)")
        return self

    def transport(self) -> str:
        """The transport in force: 'auto' is 'view' for sensing and for the safety filter (whose
        proximity sensor lists the robots in range on the view), and where the neighbour keys
        would cost much more: a mean degree above VIEW_ABOVE_DEGREE, where keys deliver n (1 +
        degree) messages a tick against n views (measured in docs/benchmarks.md: a complete
        graph of 20 misses 35-60 % of its realtime ticks on keys, 0.1 % on views); 'keys' (the
        contract's per-neighbour keys and ACL) otherwise."""
        if self.tracker.transport == "auto":
            if self.sensing is not None or self.safety.enabled:
                return "view"
            return "view" if self._mean_degree > VIEW_ABOVE_DEGREE else "keys"
        return self.tracker.transport

    @model_validator(mode="after")
    def _safety(self):
        sf = self.safety
        if sf.enabled and self.tracker.transport == "keys":
            raise ValueError("safety needs tracker.transport view or auto (the robots in range change every "
                             "tick; the proximity sensor reports them on robot/<id>/view)")
        if sf.enabled:
            reach = safe_distance(self) + 2 * self.robots.speed / self.tracker.pose_hz
            if sf.range < reach:
                raise ValueError(f"safety.range {sf.range:g} m is shorter than the safe distance plus one tick "
                                 f"of both robots' travel ({reach:.3f} m): a robot out of range could come "
                                 f"too close before it is seen")
        if self.arena is not None and self.robots.poses is not None:
            try:
                check_arena(self.arena, self.robots.radius, self.robots.id_list(), self.robots.poses)
            except ConfigError as exc:
                raise ValueError(str(exc)) from None
        self._circle_fits()
        return self

    def _circle_fits(self) -> None:
        """A circle the bodies cannot share, asked for by a criterion that then cannot pass, is a
        config error with the numbers (a run would stall silently). Only for a run that would
        fail for it: bodies, a circle criterion, and the filter on or contacts not allowed."""
        if not (self.law.circling and self.criterion_kind() == "circle"
                and self.robots.radius > 0 and (self.safety.enabled or not self.criterion.allow_contact)):
            return
        r = self.robots.speed / abs(self.law.omega0)
        n = self.robots.n
        if self.safety.enabled:  # the circle the filter leaves untouched, not only one the bodies fit on
            from fleet.control.ring_fit import following_distance, ring_capacity, ring_radius
            from fleet.control.safety import Barrier

            bar = Barrier.of(self)
            fits = ring_capacity(bar, r, self.robots.speed, circle_capacity(r, bar.distance))
            if n > fits:
                need = math.ceil(ring_radius(bar, n, self.robots.speed) * 100) / 100  # advice that passes
                what = (f"under the safety filter ({bar.distance:.2f} m apart at margin {self.safety.margin:g} m, "
                        f"and a robot following another at {self.robots.speed:g} m/s is braked closer than "
                        f"{following_distance(bar, self.robots.speed):.2f} m at safety.gain {self.safety.gain:g})")
        else:
            fits = circle_capacity(r, 2 * self.robots.radius)
            need = 2 * self.robots.radius / (2 * math.sin(math.pi / n))
            what = "touching"
        if n > fits:
            raise ValueError(f"a {r:.2f} m circle (robots.speed / |law.omega0|) holds at most {fits} robots of "
                             f"radius {self.robots.radius:g} m {what}; this experiment has {n}: the circle cannot "
                             f"form (give a radius of at least {need:.2f} m, |omega0| <= "
                             f"{self.robots.speed / need:.4g}, or criterion.kind none to study it)")
        if self.arena is not None:
            x0, x1, y0, y1 = self.arena.area
            room = min(x1 - x0, y1 - y0) - 2 * (self.robots.radius + (self.safety.margin / 2 if self.safety.enabled
                                                                     else 0.0))
            if 2 * r > room:
                raise ValueError(f"a {r:.2f} m circle (robots.speed / |law.omega0|) needs {2 * r:.2f} m across; the "
                                 f"arena leaves its centres {room:.2f} m (less the bodies and half the margin): "
                                 f"the circle cannot form in it")

    def latency_s(self) -> float:
        """The command latency the safety margin covers: configured, or 0 in lockstep (the
        tracker waits for every command before it steps) and one tick in realtime."""
        if self.safety.latency_s is not None:
            return self.safety.latency_s
        return 0.0 if self.clock.mode == "lockstep" else 1.0 / self.tracker.pose_hz

    @model_validator(mode="after")
    def _topology(self):
        ids = self.robots.id_list()
        if self.topology.kind == "edges":
            for a, b in self.topology.edges:
                for rid in (a, b):
                    if rid not in ids:
                        raise ValueError(f"topology.edges names unknown robot {rid!r}")
        try:
            g = self.graph()
        except ValueError as exc:
            raise ValueError(f"topology: {exc}") from None
        if not g.is_connected():
            raise ValueError("topology: the graph is not connected")
        return self

    @cached_property
    def _mean_degree(self) -> float:
        """Neighbours a robot has on average (once per experiment: a large graph takes a while)."""
        return self.graph().mean_degree()

    def graph(self) -> Graph:
        """The topology as a Graph (built once: the progress view asks for it every check, and a
        complete graph of 500 takes a second to build)."""
        return self._graph

    @cached_property
    def _graph(self) -> Graph:
        ids = self.robots.id_list()
        if self.topology.kind == "edges":
            index = {rid: k for k, rid in enumerate(ids)}
            return make_graph("edges", len(ids), [(index[a], index[b]) for a, b in self.topology.edges],
                              directed=self.topology.directed)
        return make_graph(self.topology.kind, len(ids))

    def criterion_kind(self) -> str:
        if self.criterion.kind != "auto":
            return self.criterion.kind
        if self.law.name == "custom":
            return "circle" if self.criterion.radius is not None else "none"
        return "circle" if self.law.circling else "parallel"

    @model_validator(mode="after")
    def _criterion(self):
        c = self.criterion
        if isinstance(c.radius, float) and not 0 < c.radius <= MAX_COORD:
            raise ValueError(f"criterion.radius must be > 0 m or any (got {c.radius:g})")
        if c.radius is not None and c.kind not in ("circle", "auto"):
            raise ValueError(f"criterion.radius is for kind circle (got kind {c.kind})")
        if self.criterion_kind() == "circle" and not self.law.circling and c.radius is None:
            raise ValueError(f"criterion.radius: law {self.law.label} has no omega0 to give the circle's radius: "
                             f"give criterion.radius (metres, or any)")
        return self


def circle_capacity(radius: float, gap: float) -> int:
    """The most robots a circle of this radius holds with their centres gap apart (chords
    2 r sin(pi / n) >= gap)."""
    if gap <= 0:
        return 10**9
    if gap > 2 * radius:
        return 1
    return max(1, int(math.floor(math.pi / math.asin(min(1.0, gap / (2 * radius))) + 1e-9)))


def safe_distance(exp: "Experiment") -> float:
    """The centre distance the safety filter keeps [m]: the bodies, the margin, and what both
    robots can travel during the command latency."""
    from fleet.control.safety import Barrier  # the filter's own formula, one place

    return Barrier.of(exp).distance


def resolve(exp: Experiment) -> Experiment:
    """Make ids and initial poses explicit (seeded), so the result reproduces the run alone."""
    robots = exp.robots
    poses = robots.poses
    if poses is None:
        poses = draw_poses(robots.random or RandomInit(), robots.n, exp.seed)
    new_robots = robots.model_copy(update={"ids": robots.id_list(), "count": robots.n, "poses": poses, "random": None})
    if exp.arena is not None and robots.poses is None:
        check_arena(exp.arena, robots.radius, robots.id_list(), poses)
    return exp.model_copy(update={"robots": new_robots})
