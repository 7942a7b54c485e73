"""The viewer channels of one recording (and its live view): /tf, /scene, /log and /metrics.

Fed with the payloads the recorder writes; it keeps the latest true and fused pose of each
robot (as bytes: decoding waits until a frame is due) and emits /tf, /scene and /metrics at most ``hz``
times a second of sim time, when a tick is complete, which it knows when truth of a later
tick arrives or the file ends. Derived data only: analysis never reads these channels, and a
payload it cannot read is simply not drawn.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from typing import Callable

import foxglove
import numpy as np
from foxglove.channels import FrameTransformsChannel, LogChannel, SceneUpdateChannel

from fleet.view import scene as S
from fleet.errors import MessageError
from fleet.view.scan import scan_number
from fleet.wire.messages import loads_bounded

TF, SCENE, LOG, METRICS = "/tf", "/scene", "/log", "/metrics"
FLEET_FRAME = "fleet"  # world -> fleet: the robots' centroid, for a view that follows them
METRICS_SCHEMA = {
    "title": "fleet.ViewMetrics", "type": "object",
    "description": "formation metrics of one frame (fleet.analysis.summary.series on the true poses); "
                   "null where a metric is not finite or not defined for the law",
    "properties": {"t": {"type": "number", "description": "sim time [s]"},
                   "ids": {"type": "array", "items": {"type": "string"}},
                   "omega": {"type": "array", "items": {"type": ["number", "null"]},
                             "description": "each robot's turn rate [rad/s], in ids order"},
                   "v": {"type": "array", "items": {"type": ["number", "null"]},
                         "description": "each robot's executed speed [m/s], in ids order (under the "
                                        "configured speed: braked by the safety filter, or stopped)"},
                   "metrics": {"type": "object", "additionalProperties": {"type": ["number", "null"]}}},
}
ROBOTS_EVERY_NS = 1_000_000_000


@dataclass(frozen=True)
class ViewSpec:
    ids: tuple[str, ...]
    edges: tuple[tuple[int, int], ...]
    metrics: Callable[[np.ndarray, np.ndarray], dict[str, float]] | None = None  # (xy (n, 2), theta (n,))
    turn: float = 0.0  # sign of omega0 for a circling law (draws the target circle), else 0
    hz: float = 10.0  # frames per second of sim time
    sensed: Callable[[np.ndarray, np.ndarray], list[tuple[int, int]]] | None = None  # sensing: edges now
    radius: float = 0.0  # body radius [m]: drawn as a circle about each robot, red while it touches
    speed: float = 0.0  # the robots' configured speed [m/s]: a robot under it is being slowed
    arena: tuple[float, float, float, float] | None = None


def spec_for(exp, sample_series=None) -> ViewSpec:
    """What the viewer draws for an experiment: its robots, its graph, its target circle, and
    the formation metrics analysis computes (fleet.analysis.summary.series), per frame;
    ``sample_series`` a SampleSeries another judge of the same ticks shares (the supervisor's
    criterion)."""
    from fleet.analysis.summary import SampleSeries

    of = sample_series or SampleSeries(exp)
    graph = of.graph

    def metrics(xy, theta):
        return {k: float(v[0]) for k, v in of(xy, theta).items()}

    turn = math.copysign(1.0, exp.law.omega0) if exp.law.circling else 0.0
    return ViewSpec(tuple(exp.robots.id_list()), tuple(tuple(e) for e in graph.edges), metrics, turn,
                    sensed=_sensed_edges(exp, graph) if exp.sensing is not None else None,
                    radius=exp.robots.radius, speed=exp.robots.speed,
                    arena=None if exp.arena is None else tuple(exp.arena.area))


def _sensed_edges(exp, graph):
    """Sensing: the graph drawn at each frame is who sees whom at that frame's true poses."""
    from fleet.control.sensing import edge_list, seen_by

    adjacency = graph.adjacency()

    def sensed(xy, theta):
        return edge_list(seen_by(exp.sensing, adjacency, xy, theta))

    return sensed


_XYT = re.compile(rb'"x":(-?[0-9.eE+-]+),"y":(-?[0-9.eE+-]+),"theta":(-?[0-9.eE+-]+)[,}]')


def _pose(payload: bytes) -> tuple[float, float, float] | None:
    """x, y, theta of a pose or truth payload: matched in the wire models' compact form, or
    parsed when it is not in that form; None unless all three are finite numbers."""
    m = _XYT.search(payload)
    try:
        if m is not None:
            p = (float(m[1]), float(m[2]), float(m[3]))
        else:
            obj = loads_bounded(payload, "pose")
            p = (float(obj["x"]), float(obj["y"]), float(obj["theta"]))
    except (MessageError, ValueError, KeyError, TypeError, OverflowError):
        return None
    return p if all(math.isfinite(v) for v in p) else None


_NUM = rb"(-?[0-9.eE+-]+)"
_TRUTH = re.compile(rb'"x":%s,"y":%s,"theta":%s,"v":%s,"omega":%s}' % ((_NUM,) * 5))


def _finite(v: float) -> float | None:
    return v if math.isfinite(v) else None


def _truth(payload: bytes) -> tuple[tuple[float, float, float] | None, float | None, float | None]:
    """(x, y, theta), v and omega of a truth payload in one match of the wire's compact form
    (_pose and scan_number otherwise); None where a value is missing or not finite."""
    m = _TRUTH.search(payload)
    try:
        x, y, th, v, om = map(float, m.groups())
    except (AttributeError, ValueError):  # not that form (no match, or not numbers): field by field
        return _pose(payload), scan_number(payload, b'"v":'), scan_number(payload, b'"omega":')
    pose = (x, y, th) if math.isfinite(x) and math.isfinite(y) and math.isfinite(th) else None
    return pose, _finite(v), _finite(om)


VIEW_TOPICS = (TF, SCENE, LOG, METRICS)  # a frame's topic travels as its index in this tuple


def view_channel(topic: str, context: foxglove.Context) -> foxglove.Channel:
    """A channel for the encoded messages of one viewer topic (the recorder process writes what
    the supervisor's viewer encoded): the same schema as the typed channel would carry."""
    from foxglove.messages import FrameTransforms, Log, SceneUpdate

    typed = {TF: FrameTransforms, SCENE: SceneUpdate, LOG: Log}.get(topic)
    if typed is None:
        schema = foxglove.Schema(name="fleet.ViewMetrics", encoding="jsonschema", data=json.dumps(METRICS_SCHEMA).encode())
        return foxglove.Channel(topic, schema=schema, message_encoding="json", context=context)
    return foxglove.Channel(topic, schema=typed.get_schema(), message_encoding="protobuf", context=context)


class _Out:
    """One viewer topic's outputs: a typed channel on a foxglove context (a recording's, or the
    live server's) and/or a sink that takes the encoded bytes (topic index, bytes, log time)."""

    __slots__ = ("channel", "sink", "index")

    def __init__(self, channel, sink, index: int):
        self.channel, self.sink, self.index = channel, sink, index

    def log(self, msg, log_time: int) -> None:
        if self.channel is not None:
            self.channel.log(msg, log_time=log_time)
        if self.sink is not None:
            self.sink(self.index, json.dumps(msg).encode() if isinstance(msg, dict) else msg.encode(), log_time)


class Viewer:
    def __init__(self, spec: ViewSpec, context: foxglove.Context | None, start_ns: int, sink=None):
        self.spec = spec
        self.start_ns = start_ns
        made = context is not None
        self.tf = _Out(FrameTransformsChannel(TF, context=context) if made else None, sink, 0)
        self.scene = _Out(SceneUpdateChannel(SCENE, context=context) if made else None, sink, 1)
        self.log = _Out(LogChannel(LOG, context=context) if made else None, sink, 2)
        self.metrics = _Out(foxglove.Channel(METRICS, schema=METRICS_SCHEMA, context=context) if made else None, sink, 3)
        self._truth: dict[str, bytes] = {}
        self._est: dict[str, bytes] = {}
        self._tick_ns: int | None = None
        self._frame_ns: int | None = None
        self._robots_ns: int | None = None
        self._bodies_ns: int | None = None  # bodies: all re-sent then; in between, those whose colour changed
        self._touching: list[bool] = []
        self._with_est = False
        self._edges = [k for e in spec.edges for k in e]
        self._dirty = False
        self.estimates = None  # or, from the observer: t -> each robot's fused pose (key, topic, payload)

    def on_truth(self, rid: str, payload: bytes, ns: int) -> None:
        if self._tick_ns is not None and ns > self._tick_ns:
            if self._frame_ns is None or self._tick_ns - self._frame_ns >= 1e9 / self.spec.hz - 1e3:
                self.emit()
        self._tick_ns = ns if self._tick_ns is None else max(ns, self._tick_ns)
        self._truth[rid] = payload
        self._dirty = True

    def on_estimate(self, rid: str, payload: bytes) -> None:
        self._est[rid] = payload
        self._dirty = True

    def on_event(self, name: str, payload: bytes, ns: int) -> None:
        try:
            obj = loads_bounded(payload, "event")
        except MessageError:
            return
        if not isinstance(obj, dict):
            return
        counts = obj.get("counts") if isinstance(obj.get("counts"), dict) else {}
        self.log.log(S.log(ns, name, str(obj.get("kind", "?")), str(obj.get("detail", ""))[:2000], counts),
                     log_time=ns)

    def emit(self) -> None:
        """Publish the frame collected so far (once; again only after new samples)."""
        if not self._dirty or self._tick_ns is None:
            return
        ns = self._frame_ns = self._tick_ns
        self._dirty = False
        if self.estimates is not None:
            self._est.update({r: got[2] for r, got in self.estimates((ns - self.start_ns) / 1e9).items()})
        read = {r: _truth(b) for r, b in self._truth.items()}  # each payload matched once a frame
        truth = {r: got[0] for r, got in read.items() if got[0] is not None}
        est = {r: p for r, p in ((r, _pose(b)) for r, b in self._est.items()) if p is not None}
        self.tf.log(S.transforms(ns, truth, est, FLEET_FRAME), log_time=ns)
        if self._robots_ns is None or ns - self._robots_ns >= ROBOTS_EVERY_NS or (est and not self._with_est):
            # robot entities follow /tf by themselves; re-sent now and then for late viewers and seeks
            self._robots_ns, self._with_est = ns, bool(est)
            self.scene.log(S.robots(ns, list(self.spec.ids), bool(est)), log_time=ns)
        if len(truth) < len(self.spec.ids):
            return
        xy = np.array([truth[r][:2] for r in self.spec.ids])
        theta = np.array([truth[r][2] for r in self.spec.ids])
        m = self.spec.metrics(xy, theta) if self.spec.metrics is not None else {}
        circle = None
        target = m.get("target_radius")
        if self.spec.turn and target is not None and math.isfinite(target):
            # the circle the robots' rotation centres should share (Fig. 2), about their mean
            c = (xy + self.spec.turn * target * np.stack([-np.sin(theta), np.cos(theta)], axis=1)).mean(axis=0)
            circle = (float(c[0]), float(c[1]), target)
        edges = self._edges if self.spec.sensed is None else [k for e in self.spec.sensed(xy, theta) for k in e]
        touching = S.touching(xy, self.spec.radius, self.spec.arena)
        self.scene.log(S.shapes(ns, xy.tolist(), edges, circle, self.spec.arena), log_time=ns)
        if self.spec.radius > 0:
            resend = self._bodies_ns is None or ns - self._bodies_ns >= ROBOTS_EVERY_NS
            which = None if resend else [i for i, (a, b) in enumerate(zip(touching, self._touching)) if a != b]
            if which is None or which:
                if resend:
                    self._bodies_ns = ns
                self.scene.log(S.bodies(ns, list(self.spec.ids), self.spec.radius, touching, which), log_time=ns)
            self._touching = touching
        omega = [read[r][2] for r in self.spec.ids]
        speeds = [read[r][1] for r in self.spec.ids]
        m["slowed"] = float(sum(v is not None and abs(v) < self.spec.speed - 1e-9 for v in speeds))
        m["touching"] = float(sum(touching))
        self.metrics.log({"t": (ns - self.start_ns) / 1e9, "ids": list(self.spec.ids), "omega": omega, "v": speeds,
                          "metrics": {k: (v if math.isfinite(v) else None) for k, v in m.items()}}, log_time=ns)
