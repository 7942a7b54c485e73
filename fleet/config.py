"""Experiment configuration: the pydantic models and their resolution.

Every field carries its unit and default in ``Field(description=...)``; unknown keys are
refused everywhere (``extra="forbid"``). ``resolve`` draws seeded initial poses and fixes ids
and edges, so a resolved experiment is fully explicit and is what the recording stores as
``fleet.config``. Reading files and metadata records: fleet.config_io.
"""

from __future__ import annotations

import math
import re
from functools import cached_property
from typing import Annotated, Any, Literal

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, field_validator, model_validator

from fleet.control import placement
from fleet.control.graph import Graph, make_graph
from fleet.errors import ConfigError
from fleet.wire.keys import ID_PATTERN, is_id

LAWS = ("parallel-heading", "parallel-normalized", "parallel-vision", "circular-heading", "circular-vision")
# laws that need what no robot measures (neighbour headings, shape variables): fleet sim only
SIM_ONLY_LAWS = {
    "parallel-heading": "(4) needs the neighbours' headings, which no robot measures",
    "parallel-normalized": "(12) needs the neighbours' headings, which no robot measures",
    "circular-heading": "(6) needs the shape variables (neighbours' headings), which no robot measures",
}
MAX_CONFIG_BYTES = 1 << 20
MAX_TICKS = 10_000_000  # duration x rate bound of one run (fleet sim steps, tracker ticks)


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


BODY_RADIUS = 0.15  # [m]: the paper's Scarab (20 x 22.2 cm), like the speed and turn-rate defaults
MAX_COORD = 1e4  # [m]: a lab's floor many times over; far beyond, positions and their products overflow
MAX_ANGLE = 1e3  # [rad]: any heading, wrapped many times; beyond, sin/cos lose every digit
Coord = Annotated[float, Field(ge=-MAX_COORD, le=MAX_COORD)]
Angle = Annotated[float, Field(ge=-MAX_ANGLE, le=MAX_ANGLE)]


class PoseSpec(Strict):
    x: Coord = Field(description="initial x [m], world frame")
    y: Coord = Field(description="initial y [m], world frame")
    theta: Angle = Field(description="initial heading [rad], from the world x axis, counter-clockwise")


class RandomInit(Strict):
    area: tuple[Coord, Coord, Coord, Coord] = Field(
        (-1.5, 1.5, -1.5, 1.5), description="xmin, xmax, ymin, ymax [m] of the uniform draw"
    )
    min_separation: float = Field(0.4, ge=0.0, le=100.0, description="minimum distance between robots [m]")
    heading: tuple[Angle, Angle] = Field(
        (-math.pi, math.pi), description="range of the uniform heading draw [rad]"
    )

    @model_validator(mode="after")
    def _ordered(self):
        x0, x1, y0, y1 = self.area
        if not (x0 < x1 and y0 < y1):
            raise ValueError("area must be xmin < xmax, ymin < ymax")
        if not self.heading[0] <= self.heading[1]:
            raise ValueError("heading range must be (low, high) with low <= high")
        return self


class Robots(Strict):
    count: int | None = Field(None, ge=1, le=500, description="number of robots; ids become r1..rN")
    ids: list[str] | None = Field(None, max_length=500, description=f"explicit robot ids, {ID_PATTERN}")
    speed: float = Field(0.2, gt=0.0, le=10.0, description="forward speed v [m/s] (Scarab: 0.2)")
    omega_max: float = Field(1.5, gt=0.0, le=100.0, description="turn-rate limit [rad/s] (Scarab: 1.5)")
    radius: float = Field(BODY_RADIUS, ge=0.0, le=10.0,
                          description="body radius [m]: two robots touch when their centres are closer than "
                                      "twice it (Scarab, 20 x 22.2 cm: a bounding circle of 0.15 m; 0: points)")
    on_contact: Literal["stop", "pass"] = Field(
        "stop", description="what the plant does at a contact: stop (both robots stop where they touched, "
                            "for the rest of the run, as a crash would) or pass (through each other, the "
                            "paper's point robots; contacts are still counted)")
    poses: list[PoseSpec] | None = Field(None, description="explicit initial poses, one per robot")
    random: RandomInit | None = Field(None, description="seeded random initial poses (default if no poses)")

    @field_validator("ids")
    @classmethod
    def _ids(cls, ids):
        if ids is None:
            return ids
        for rid in ids:
            if not is_id(rid):
                raise ValueError(f"robot id {rid!r} must match {ID_PATTERN}")
        if len(set(ids)) != len(ids):
            raise ValueError("robot ids must be unique")
        return ids

    @model_validator(mode="after")
    def _consistent(self):
        if self.count is None and self.ids is None:
            raise ValueError("give robots.count or robots.ids")
        if self.count is not None and self.ids is not None and self.count != len(self.ids):
            raise ValueError(f"count {self.count} disagrees with {len(self.ids)} ids")
        if self.poses is not None and len(self.poses) != self.n:
            raise ValueError(f"{len(self.poses)} poses given for {self.n} robots")
        if self.poses is not None and self.random is not None:
            raise ValueError("give either poses or random, not both")
        if self.poses is None:
            rnd = self.random or RandomInit()
            if rnd.min_separation < 2 * self.radius:
                raise ValueError(f"random.min_separation {rnd.min_separation:g} m is less than 2 x radius "
                                 f"({2 * self.radius:g} m): robots could start inside each other")
            check_fits(rnd, self.n)
        else:
            overlap = placement.first_overlap([(p.x, p.y) for p in self.poses], 2 * self.radius)
            if overlap is not None:
                i, j, d = overlap
                raise ValueError(f"robots {self.id_list()[i]} and {self.id_list()[j]} start {d:.3f} m apart: "
                                 f"their bodies overlap (2 x radius = {2 * self.radius:g} m)")
        return self

    @property
    def n(self) -> int:
        return self.count if self.count is not None else len(self.ids)

    def id_list(self) -> list[str]:
        return list(self.ids) if self.ids is not None else [f"r{k + 1}" for k in range(self.n)]


class Topology(Strict):
    kind: Literal["complete", "ring", "path", "star", "cycle", "edges"] = Field(
        "complete", description="named topology (cycle: directed, r1 senses r2, ..., rn senses r1, in the "
                                "robots' order: the cyclic-pursuit graph), or 'edges' for an explicit list"
    )
    edges: list[tuple[str, str]] | None = Field(None, max_length=249_500,  # every ordered pair of 500 robots
                                                description="edges by robot id (kind: edges): undirected pairs, "
                                                            "or with directed [from, to]: from senses to")
    directed: bool = Field(False, description="kind edges: each edge [from, to] says only that from senses to")

    @model_validator(mode="before")
    @classmethod
    def _shorthand(cls, data):
        if isinstance(data, str):
            return {"kind": data}
        if isinstance(data, dict):
            if "edges" in data and "kind" not in data:
                data = {**data, "kind": "edges"}
            edges = data.get("edges")
            if isinstance(edges, list):  # a before-validator hands on Python objects: strict wants tuples
                data = {**data, "edges": [tuple(e) if isinstance(e, list) else e for e in edges]}
        return data

    @model_validator(mode="after")
    def _edges_given(self):
        if self.kind == "edges" and not self.edges:
            raise ValueError("kind 'edges' needs a non-empty edges list")
        if self.kind != "edges" and self.edges is not None:
            raise ValueError(f"edges given with kind {self.kind!r}; use kind: edges")
        if self.directed and self.kind != "edges":
            raise ValueError(f"directed is for kind edges (kind {self.kind!r} has its own direction)")
        return self


class Sensing(Strict):
    """Neighbours by sight (paper Sec. IX's open question): at every tick robot i's neighbours
    are the robots of its topology that its camera sees (fleet.control.sensing): a directed,
    switching graph. The tracker then sends each robot, on robot/<id>/view, only what it sees."""

    range: float | None = Field(None, gt=0, le=1e4, description="proximity: see robots at most this far [m] "
                                                               "(none: any distance)")
    fov_deg: float = Field(360.0, gt=0, le=360.0, description="field of view centred on the heading [deg] "
                                                              "(360: all around)")
    occlusion: bool = Field(False, description="a robot hidden behind a nearer one (within its angular "
                                               "width, body_radius) is not seen")
    body_radius: float = Field(0.1, gt=0, le=10.0, description="a robot's radius for occlusion [m] (Scarab: ~0.1)")

    def fov(self) -> float:
        """The field of view [rad]."""
        return math.radians(self.fov_deg)

    def sense_range(self) -> float:
        return math.inf if self.range is None else self.range


def _law_param(v):
    """A custom law's keyword argument: a finite number, a bool, a string or a list of numbers."""
    def number(x):
        return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)

    if isinstance(v, (bool, str)) or number(v) or (isinstance(v, list) and len(v) <= 10_000 and all(map(number, v))):
        return v
    raise ValueError("a law parameter is a finite number, a bool, a string or a list of numbers "
                     f"(got {type(v).__name__})")


LawParam = Annotated[Any, AfterValidator(_law_param)]
FUNCTION_PATTERN = r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*:[A-Za-z_][A-Za-z0-9_]*$"


class Law(Strict):
    name: Literal[LAWS + ("custom",)] = Field(
        description="control law, by paper equation (docs/design.md), or custom: a Python callable of your own "
                    "(law.function; docs/laws.md)")
    kappa: float | None = Field(None, description="formation gain of a built-in law: < 0 for parallel laws "
                                                  "(4)(12)(18), > 0 for circular (6)(19); a custom law takes its "
                                                  "gains in params")
    omega0: float = Field(0.0, description="circling rate omega0 [rad/s] of (6)/(19); radius = speed/omega0")
    form: Literal["no-division", "printed"] = Field(
        "no-division", description="law (18): 'printed' divides as in the paper; 'no-division' solves (17) with own turn rate"
    )
    singular_eps: float = Field(1e-3, gt=0.0, description="law (18) printed: |denominator| below this is singular")
    function: str | None = Field(None, max_length=200, pattern=FUNCTION_PATTERN,
                                 description="custom: module:callable; the module is looked up beside the "
                                             "experiment file, then on sys.path")
    params: dict[str, LawParam] = Field(default_factory=dict, max_length=64,
                                        description="custom: keyword arguments of the callable, checked against "
                                                    "its signature before anything starts")
    rates: bool = Field(False, description="custom: true: the estimator supplies optical flow and loom (a track "
                                           "fit per neighbour); false: they are NaN")
    file: str | None = Field(None, max_length=4096,
                             description="custom: the module's source file, absolute; fleet finds it and sets it "
                                         "(the recording carries the file itself)")
    sha256: str | None = Field(None, pattern=r"^[0-9a-f]{64}$",
                               description="custom: the source file's sha256; fleet sets it, and every process "
                                           "that imports the law checks it")

    @model_validator(mode="after")
    def _signs(self):
        if self.name == "custom":
            return self._custom()
        for what in ("function", "file", "sha256"):
            if getattr(self, what) is not None:
                raise ValueError(f"law.{what} is for name: custom (law {self.name} is built in)")
        if self.params or self.rates:
            raise ValueError(f"law.{'params' if self.params else 'rates'} is for name: custom "
                             f"(law {self.name} is built in)")
        if self.kappa is None:
            raise ValueError(f"law {self.name} needs kappa")
        if self.name.startswith("parallel") and not self.kappa < 0:
            raise ValueError(f"kappa must be < 0 for {self.name} (got {self.kappa})")
        if self.name.startswith("circular"):
            if self.omega0 == 0:
                raise ValueError(f"omega0 must be non-zero for {self.name}")
            # the balanced circle is stable for kappa * omega0 > 0 (Sec. III-B): a clockwise
            # circle (omega0 < 0) needs kappa < 0; the opposite sign drives the centres apart
            if not self.kappa * self.omega0 > 0:
                want = "> 0" if self.omega0 > 0 else "< 0"
                raise ValueError(f"kappa must have the sign of omega0 ({want} for omega0 = {self.omega0:g}) "
                                 f"for {self.name} (got {self.kappa:g})")
        return self

    def _custom(self):
        if self.function is None:
            raise ValueError("law name: custom needs law.function (module:callable, e.g. pursuit:omega)")
        if self.kappa is not None or self.omega0 != 0:
            raise ValueError(f"law.{'kappa' if self.kappa is not None else 'omega0'} is a built-in law's gain; "
                             f"a custom law takes its own in law.params")
        for key in self.params:
            if not key.isidentifier() or key == "m":
                raise ValueError(f"law.params: {key!r} is not a keyword argument name")
        return self

    @property
    def circling(self) -> bool:
        """A built-in circular law (6), (19): its circle has radius speed / |omega0|."""
        return self.name.startswith("circular")

    @property
    def wants_rates(self) -> bool:
        """Does the law read optical flow and loom (the estimator then fits a track per neighbour)?"""
        return self.name == "parallel-vision" or (self.name == "custom" and self.rates)

    @property
    def label(self) -> str:
        """The law as a console line names it."""
        return f"custom {self.function}" if self.name == "custom" else self.name


class Avoidance(Strict):
    enabled: bool = Field(False, description="add the spacing term (22) to the law, giving (23)/(24)")
    kappa_p: float = Field(0.05, gt=0.0, description="spacing gain kappa_p > 0 of (22)")
    d0: float = Field(0.5, gt=0.0, description="desired neighbour distance d0 [m] of f = d0/l + log l (21)")


class Criterion(Strict):
    kind: Literal["auto", "circle", "parallel", "none"] = Field(
        "auto", description="formation to check; auto: circle for circular laws, parallel for parallel laws, "
                            "none for a custom law"
    )
    radius: float | Literal["any"] | None = Field(
        None, description="circle: the robots' positions on one circle about their mean, equally spaced, of this "
                          "radius [m] (any: whatever its radius); for a law without omega0. none: the built-in "
                          "circular laws' circle of centres, radius speed / |omega0|")
    center_tol: float | None = Field(None, gt=0, description="circle: max distance of any centre c_i from their "
                                                            "mean [m]; none: max(5 cm, noise_factor x the fused "
                                                            "centre error) (fleet.analysis.tolerances)")
    radius_tol: float | None = Field(None, gt=0, description="circle: max |distance to centre - v/omega0| [m]; "
                                                            "none: as center_tol")
    spacing_tol_deg: float | None = Field(None, gt=0, description="circle: max deviation of phase gaps from 360/n "
                                                                 "[deg]; none: max(5 deg, noise_factor x sqrt 2 x "
                                                                 "the fused centre error / radius)")
    heading_tol_deg: float | None = Field(None, gt=0, description="parallel: max heading deviation from the mean "
                                                                 "[deg]; none: max(2 deg, noise_factor x the fused "
                                                                 "heading error)")
    noise_factor: float = Field(3.0, ge=0, le=100.0, description="unset tolerances are this many times the fused "
                                                                 "pose error the robots steer on (the configured "
                                                                 "tracker's; 0 in fleet sim), never below the "
                                                                 "paper's; 0: always the paper's")
    stop_on_pass: bool = Field(False, description="fleet run: stop once the criterion has held for hold_s; the run "
                                                  "(fleet sim's too) is then judged on the first hold_s it held, not "
                                                  "on holding to the end")
    hold_s: float = Field(5.0, ge=0, description="how long the criterion must hold to count as reached [s]")
    allow_contact: bool = Field(False, description="true: a run whose robots touched (or left the arena) may "
                                                   "still pass, for studying the bare laws; contacts are "
                                                   "reported either way")


class Arena(Strict):
    """The tracked area, a rectangle: a robot whose body crosses its edge has a contact with
    the arena; the safety filter keeps every robot inside."""

    area: tuple[Coord, Coord, Coord, Coord] = Field(description="xmin, xmax, ymin, ymax [m]")

    @model_validator(mode="after")
    def _ordered(self):
        x0, x1, y0, y1 = self.area
        if not (x0 < x1 and y0 < y1):
            raise ValueError("area must be xmin < xmax, ymin < ymax")
        return self


class Safety(Strict):
    """A control barrier function filter on every robot (fleet.control.safety): each agent
    limits its own speed so that, with every robot near it doing its share, no two bodies come
    closer than 2 radius + margin (and none leaves the arena). docs/design.md, Safety."""

    enabled: bool = Field(False, description="filter every command (off: the paper's bare laws)")
    range: float = Field(1.0, gt=0, le=100.0, description="proximity sensor: each robot is told the positions "
                                                          "of the robots within this distance [m]")
    margin: float = Field(0.08, ge=0, le=10.0,
                          description="distance kept beyond the bodies [m]: the error of two fused positions "
                                      "(default tracker: 3.0 cm RMS, 7.8 cm at the 99.9th percentile; "
                                      "docs/safety.md)")
    gain: float = Field(5.0, gt=0, le=1000.0, description="barrier decay rate gamma [1/s]: the distance to the "
                                                          "safe set may shrink by at most 1 - exp(-gamma dt) "
                                                          "of itself per tick")
    heading_error_deg: float = Field(10.0, ge=0, le=45.0, description="error of the own fused heading the "
                                                                      "filter allows for [deg] (default tracker: "
                                                                      "1.9 deg RMS, 9.2 at the 99.9th percentile)")
    latency_s: float | None = Field(None, ge=0, le=5.0, description="command latency the margin covers [s] "
                                                                     "(none: 0 in lockstep, one tick in realtime)")
    steer: bool = Field(True, description="true: the filter chooses v and omega together and turns a robot away "
                                          "from the robots ahead of it; false: it limits v only (omega the law's), "
                                          "which brakes dense fleets into a standstill (docs/safety.md)")
    lookahead: float = Field(0.5, gt=0, le=10.0, description="steer: a turn is judged by the speed the barrier "
                                                             "would allow along the heading it reaches this long "
                                                             "ahead, so that turning away buys speed [s]")
    deadlock_s: float = Field(2.0, gt=0, le=600.0, description="a robot that stands (under 10 % of its speed) "
                                                               "this long while its law wants it to move is in "
                                                               "deadlock, and heads for the open side [s]")
    orbit: float | None = Field(None, ge=-1e4, le=1e4,
                                description="steer: the radius [m] of the circle the law keeps each robot on, "
                                            "signed as its turn (+ counter-clockwise; 0: none), by which a turn is "
                                            "priced; none: speed / omega0 for the built-in circular laws, 0 for the "
                                            "others (a custom law that circles gives its own)")
    resolve_deadlocks: bool = Field(True, description="a robot in deadlock heads for the open side (through the "
                                                      "filter, so no closer to anyone than it allows); false: "
                                                      "deadlocks are only reported")


class Camera(Strict):
    rate_hz: float = Field(30.0, gt=0, le=1000.0, description="overhead camera fix rate [Hz]")
    sigma_xy: float = Field(0.02, ge=0, description="position noise sigma [m] (paper: 2 cm)")
    sigma_theta_deg: float = Field(5.0, ge=0, description="heading noise sigma [deg] (paper: 5 deg)")
    dropout: float = Field(0.05, ge=0, le=1, description="probability a fix is lost")
    outlier: float = Field(0.0, ge=0, le=1, description="probability a fix is a gross outlier (0.5 m off)")
    latency_s: float = Field(0.0, ge=0, le=5.0, description="delay of a fix [s]")
    # what real overhead trackers add to white noise, on by default and calibrated to a fused
    # error of ~2 cm and ~2 deg RMS (white alone, the paper's stated noise: ~0.35 cm, ~0.5 deg;
    # configs/paper/ set these to 0 to run the tracker the paper states)
    bias_xy: float = Field(0.01, ge=0, le=1.0, description="per-robot constant offset, sigma per axis [m] "
                                                          "(marker placement, lens calibration)")
    bias_theta_deg: float = Field(2.0, ge=0, le=90.0, description="per-robot constant heading offset, sigma [deg]")
    correlated_xy: float = Field(0.015, ge=0, le=1.0, description="time-correlated (first-order Gauss-Markov) "
                                                                 "position error, stationary sigma [m]")
    correlated_theta_deg: float = Field(4.0, ge=0, le=90.0, description="Gauss-Markov heading error, sigma [deg]")
    correlation_s: float = Field(1.0, gt=0, le=600.0, description="correlation time of that error [s]")
    lost_rate_hz: float = Field(0.02, ge=0, le=10.0, description="rate of lost tracks per robot (no fix at all) [1/s]")
    lost_s: float = Field(1.5, ge=1.0, le=60.0, description="mean length of a lost track, at least 1 s [s]")


class Odometry(Strict):
    wheel_base: float = Field(0.21, gt=0, description="differential-drive wheel base [m] (Scarab: 0.21)")
    sigma_wheel: float = Field(0.01, ge=0, description="wheel speed noise sigma [m/s] per wheel")
    slip_rate_hz: float = Field(0.05, ge=0, le=10.0, description="rate of wheel slip events per robot [1/s]")
    slip_s: float = Field(0.5, gt=0, le=10.0, description="length of a slip event [s]")
    slip_fraction: float = Field(0.3, ge=0, le=1.0, description="during a slip one wheel's measured speed is off "
                                                              "by up to this fraction")


class Noise(Strict):
    enabled: bool = Field(True, description="false: the tracker publishes ground truth as the fused pose")
    camera: Camera = Camera()
    odometry: Odometry = Odometry()


class Clock(Strict):
    mode: Literal["lockstep", "realtime"] = Field("lockstep", description="lockstep: deterministic; realtime: wall clock")
    time_scale: float = Field(1.0, ge=0.01, le=1000.0, description="realtime: sim seconds per wall second")
    tick_timeout_s: float = Field(2.0, gt=0, le=600.0,
                                  description="lockstep: wall time to wait for each robot's command [s]")
    rejoin_s: float = Field(10.0, ge=0, le=600.0,
                            description="lockstep: wall time a robot whose liveliness went away mid-run (its relay "
                                        "router restarting, its link flapping) has to come back before the run "
                                        "steps without it; the tick is then published again for it [s]")
    max_lag_s: float = Field(1.0, gt=0, le=3600.0,
                             description="realtime: a run whose tracker falls this far behind its wall-clock "
                                         "schedule fails (it is then not running in real time) [s]")
    max_missed_frac: float = Field(0.02, ge=0.0, le=1.0,
                                   description="realtime: a run fails when more than this fraction of its robot-ticks "
                                               "had no answer to the previous tick by the tick (the robot was steered "
                                               "by an older command); 0.02 allows a one-tick hiccup every 2.5 s at "
                                               "20 Hz, and a lost link fails the run")


VIEW_ABOVE_DEGREE = 8  # transport auto: views when robots have more neighbours than this on average


class Tracker(Strict):
    pose_hz: float = Field(20.0, gt=0, le=1000.0, description="rate of pose/position publication and control ticks [Hz]")
    physics_substeps: int = Field(5, ge=1, le=100, description="plant integration steps per pose tick")
    watchdog_s: float = Field(0.5, gt=0, le=60.0,
                              description="stop a robot whose command is older than this (sim time) [s]")
    transport: Literal["auto", "keys", "view"] = Field(
        "auto", description="auto: view with sensing or safety, or when a robot has more than 8 neighbours on "
                            "average (bench/transport.py), keys otherwise; keys: each robot's pose and position on "
                            "their own keys (each agent subscribes to its "
                            "pose and one position key per neighbour); view: one message per robot per tick on "
                            "robot/<id>/view with its pose and its neighbours' positions (one subscription per "
                            "agent: cheaper on large graphs)")


class Agent(Strict):
    stale_s: float = Field(0.5, gt=0, description="drop a neighbour whose newest position is older than this [s]")
    derivative_window_s: float = Field(
        0.5, gt=0, description="least-squares window of the flow/loom estimator [s]; velocity lag = half of it")


class Plots(Strict):
    at: list[float] | None = Field(
        None, max_length=12, description="fleet analyze: the moments of the snapshot panels [s] (default: four "
                                         "spread over the run), e.g. the paper's figure times; those "
                                         "after the recording's end are left out")

    @field_validator("at")
    @classmethod
    def _at(cls, v):
        if v is not None and (not v or any(t < 0 for t in v)):
            raise ValueError("plots.at: one or more times >= 0 [s]")
        return v


class Record(Strict):
    truth_hz: float = Field(10.0, gt=0, le=1000.0, description="fleet sim: truth channel rate [Hz]")


ROS_TOPIC = r"^/?[A-Za-z_~{][A-Za-z0-9_/{}]*$"  # a ROS 2 topic name, with {id} placeholders
ROS_DOMAIN_MAX = 232  # ROS 2 domain ids a Fast DDS participant can take on Linux (0..232)


def _topic(value: str, what: str, needs_id: bool) -> str:
    """A ROS 2 topic name (with {id} where one topic a robot is needed), or ValueError."""
    if not re.match(ROS_TOPIC, value) or "//" in value or value.endswith("/"):
        raise ValueError(f"{what} {value!r} is not a ROS 2 topic name")
    if needs_id and "{id}" not in value:
        raise ValueError(f"{what} {value!r} must contain {{id}} (one topic per robot)")
    rest = value.replace("{id}", "")
    if "{" in rest or "}" in rest:
        raise ValueError(f"{what} {value!r}: the only placeholder is {{id}}")
    return value


class Ros2Topics(Strict):
    """Per-robot topic templates; {id} is the robot's id (or its mocap name, for mocap)."""

    cmd: str = Field("/{id}/cmd_vel", description="commands out (Twist or TwistStamped: ros2.cmd_type)")
    odom: str = Field("/{id}/odom", description="nav_msgs/Odometry in: the base's wheel odometry")
    mocap: str = Field("/vrpn_mocap/{id}/pose", description="geometry_msgs/PoseStamped in, one per rigid body "
                                                          "(vrpn_mocap's naming); {id} is the mocap name")
    truth: str | None = Field(None, description="geometry_msgs/PoseStamped ground truth (the test world's; a lab "
                                                "has none): judged on it when given, on the mocap fixes otherwise")
    fused: str = Field("/fleet/{id}/pose", description="out: fleet's fused pose as PoseWithCovarianceStamped")

    @model_validator(mode="after")
    def _names(self):
        for what in ("cmd", "odom", "mocap", "truth", "fused"):
            value = getattr(self, what)
            if value is not None:
                _topic(value, f"topics.{what}", needs_id=True)
        return self


class Ros2Robot(Strict):
    """One robot's entries where they differ from the templates."""

    mocap_name: str | None = Field(None, max_length=128, description="its rigid body's name in the mocap "
                                                                     "(default: the robot id)")
    cmd: str | None = Field(None, description="its command topic (default: topics.cmd)")
    odom: str | None = Field(None, description="its odometry topic (default: topics.odom)")
    mocap: str | None = Field(None, description="its mocap topic (default: topics.mocap with its mocap name)")
    offset: tuple[float, float, float] = Field(
        (0.0, 0.0, 0.0), description="where the marker frame sits in the body frame: dx, dy [m], dyaw [deg] "
                                     "(the fix is the marker's pose; the body's is fused)")

    @model_validator(mode="after")
    def _names(self):
        if self.mocap_name is not None and not re.match(r"^[A-Za-z0-9_]+$", self.mocap_name):
            raise ValueError(f"mocap_name {self.mocap_name!r} must be letters, digits and _ (a topic name part)")
        for what in ("cmd", "odom", "mocap"):
            value = getattr(self, what)
            if value is not None:
                _topic(value, what, needs_id=False)
        dx, dy, dyaw = self.offset
        if not (abs(dx) <= 10 and abs(dy) <= 10 and abs(dyaw) <= 360):
            raise ValueError("offset: |dx|, |dy| <= 10 m and |dyaw| <= 360 deg")
        return self


class Ros2(Strict):
    """A lab's ROS 2 robots and mocap (tracker_sim.worlds.ros2; README, Real robots)."""

    domain_id: int = Field(0, ge=0, le=ROS_DOMAIN_MAX, description="ROS_DOMAIN_ID of fleet's ROS 2 node")
    network: Literal["loopback", "system"] = Field(
        "loopback", description="loopback: DDS confined to 127.0.0.1 (rehearsal on one machine, tests); "
                                "system: the lab's own DDS set-up (its environment, FASTDDS_* and ROS_* variables)")
    cmd_type: Literal["Twist", "TwistStamped"] = Field("Twist", description="the bases' cmd_vel message type")
    frame_id: str = Field("world", max_length=128, description="the mocap's frame: fixes in any other frame are "
                                                               "dropped and counted")
    topics: Ros2Topics = Ros2Topics()
    robots: dict[str, Ros2Robot] = Field(default_factory=dict, description="per-robot overrides, by robot id")
    fix_sigma_xy: float = Field(0.005, gt=0, le=1.0, description="the mocap fix's position noise the EKF assumes [m]")
    fix_sigma_theta_deg: float = Field(2.0, gt=0, le=90.0, description="its heading noise [deg]")
    odom_sigma_v: float = Field(0.02, gt=0, le=10.0, description="odometry speed noise the EKF assumes [m/s]")
    odom_sigma_omega: float = Field(0.1, gt=0, le=100.0, description="odometry turn-rate noise [rad/s]")
    max_fix_age_s: float = Field(0.5, gt=0, le=5.0, description="a fix captured longer ago than this is dropped "
                                                                "(and the EKF keeps this much history) [s]")
    future_s: float = Field(0.05, ge=0, le=1.0, description="a stamp further than this in the future (clock "
                                                            "skew) is dropped [s]")
    sensor_timeout_s: float = Field(1.0, gt=0, le=60.0, description="a robot with no odometry or no fix for this "
                                                                   "long is a fault: it is stopped [s]")
    on_sensor_loss: Literal["stop-all", "stop-robot"] = Field(
        "stop-all", description="a lost robot stops; stop-all: the others too, and the run ends (failed); "
                                "stop-robot: the others go on (the run still fails)")
    start_timeout_s: float = Field(10.0, gt=0, le=600.0, description="wait this long for every robot's first fix "
                                                                    "and odometry [s]")
    stop_repeats: int = Field(3, ge=2, le=100, description="zero velocity is sent this many times at every stop")

    @field_validator("frame_id")
    @classmethod
    def _frame(cls, v):
        if not v or not re.match(r"^[A-Za-z0-9_/]+$", v):
            raise ValueError(f"frame_id {v!r} must be letters, digits, _ and /")
        return v


class World(Strict):
    """Where the poses come from and where the commands go (docs/design.md, Worlds)."""

    kind: Literal["sim", "ros2"] = Field("sim", description="sim: fleet's emulator (plant, camera, odometry); "
                                                           "ros2: a lab's robots and mocap over ROS 2")
    ros2: Ros2 | None = Field(None, description="the ROS 2 side (kind ros2; defaults when left out)")

    @model_validator(mode="after")
    def _kind(self):
        if self.kind == "sim" and self.ros2 is not None:
            raise ValueError("world.ros2 given with kind sim; use kind: ros2")
        if self.kind == "ros2" and self.ros2 is None:
            return self.model_copy(update={"ros2": Ros2()})
        return self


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
        config error with the numbers (issue 33: it stalled silently). Only for a run that would
        fail for it: bodies, a circle criterion, and the filter on or contacts not allowed."""
        if not (self.law.name.startswith("circular") and self.criterion_kind() == "circle"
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


def check_fits(rnd: "RandomInit", n: int) -> None:
    s = rnd.min_separation
    if n <= 1 or s == 0:
        return
    fits = placement.capacity(rnd.area, s)
    if n > fits:
        raise ValueError(f"random: {n} robots {s:g} m apart do not fit in area {list(rnd.area)} "
                         f"(random placement fits about {int(fits)}); enlarge the area")


def draw_poses(rnd: RandomInit, n: int, seed: int) -> list[PoseSpec]:
    """Seeded uniform poses in the area with a minimum separation (fleet.control.placement)."""
    drawn = placement.draw(rnd.area, rnd.min_separation, rnd.heading, n, seed)
    if drawn is None:
        raise ConfigError(f"robots.random: cannot place {n} robots {rnd.min_separation} m apart in {rnd.area}")
    pts, headings = drawn
    return [PoseSpec(x=float(p[0]), y=float(p[1]), theta=float(h)) for p, h in zip(pts, headings)]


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


def check_arena(arena: Arena, radius: float, ids, poses) -> None:
    """Every body inside the arena at the start (ConfigError naming the first that is not)."""
    x0, x1, y0, y1 = arena.area
    for rid, p in zip(ids, poses):
        if not (x0 + radius <= p.x <= x1 - radius and y0 + radius <= p.y <= y1 - radius):
            raise ConfigError(f"robot {rid} starts at ({p.x:.3f}, {p.y:.3f}), its body outside arena.area "
                              f"{list(arena.area)}")
