"""Wire payloads: one pydantic model per key kind (JSON, extra fields refused, finite floats).

Every model carries ``ver`` (the schema version, now 1). Models are strict: no coercion
(``"0.1"`` is not a float, ``"yes"`` not a bool, ``true`` not a number). ``decode`` also refuses
payloads over a size bound, duplicate JSON keys and NaN/Infinity tokens, and raises
MessageError on anything malformed, so nodes can drop and count bad samples. The same models
give the MCAP channel schemas (``schema_for``).
"""

from __future__ import annotations

import functools
import json
import re
import typing
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from fleet.config import Arena, Avoidance, Experiment, Law, Safety
from fleet.errors import BadKeyError, MessageError
from fleet.wire.keys import parse

VERSION = 1


MAX_BYTES = 4096  # a pose with covariance is ~350 bytes; anything this large is not ours
MAX_EVENT_BYTES = 8192  # the router caps puts on events keys at the same size
MAX_DETAIL = 2000  # characters of an event's detail (senders cut longer text to this)


class Wire(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False, strict=True)
    ver: Literal[1] = VERSION


class Pose(Wire):
    """A robot's own fused pose (EKF), for that robot only."""

    seq: int = Field(ge=0, description="tracker tick")
    t: float = Field(description="sim time [s]")
    x: float = Field(description="[m]")
    y: float = Field(description="[m]")
    theta: float = Field(description="heading [rad]")
    cov: list[float] = Field(default_factory=lambda: [0.0] * 9, min_length=9, max_length=9,
                             description="3x3 covariance of (x, y, theta), row-major [m^2, rad^2]")


class Position(Wire):
    """A robot's fused position only: what its neighbours may see. No heading, by design."""

    seq: int = Field(ge=0)
    t: float
    x: float
    y: float


class Seen(BaseModel):
    """One neighbour's fused position inside a View (no ``ver`` of its own: the View has it)."""

    model_config = Wire.model_config

    id: str = Field(max_length=64, pattern=r"^[A-Za-z0-9_][A-Za-z0-9_-]*$")
    x: float
    y: float


class View(Pose):
    """Transport 'view' (fleet/<run>/robot/<id>/view, readable by robot <id> only): its own fused
    pose (the Pose fields) and its neighbours' fused positions of one tick, in one message
    instead of 1 + k."""

    seen: list[Seen] = Field(default_factory=list, max_length=1000, description="neighbours' fused positions")
    near: list[Seen] = Field(default_factory=list, max_length=1000,
                             description="safety on: the fused positions of the other robots within "
                                         "safety.range (the proximity sensor), those not in seen")


def seen_bytes(seen: Seen) -> bytes:
    """One Seen entry as it appears inside an encoded View (fleet.wire.batch splices views of them)."""
    return seen.model_dump_json().encode()


def view_bytes(neighbours: int) -> int:
    """Size bound of a View with that many neighbours (a Seen entry is ~60 bytes)."""
    return 1024 + 96 * neighbours


class Truth(Wire):
    """Ground truth of the plant, for the recorder only."""

    t: float
    x: float
    y: float
    theta: float
    v: float = Field(description="forward speed [m/s]")
    omega: float = Field(description="turn rate [rad/s]")


class Cmd(Wire):
    """A velocity command from agent <id>, answering the pose of tick seq."""

    t: float = Field(description="sim time of the pose it answers [s]")
    seq: int = Field(ge=0, description="tick of the pose it answers")
    v: float = Field(description="[m/s]")
    omega: float = Field(description="[rad/s]")
    safe: bool = Field(False, description="true if this is a safe fallback (stale pose, bad law value)")


class Clock(Wire):
    seq: int = Field(ge=0)
    t: float


# a tracker fault event's detail that begins so: the world kept the run from starting (one
# problem an event); the supervisor's verdict is then "refused", exit 2
WORLD_NOT_STARTED = "world: not started: "


class Event(Wire):
    """A lifecycle step, warning, fault or counts report. Who sent it is the key it came on
    (fleet/<run>/robot/<id>/events, tracker/events, supervisor/events), never ``source``."""

    source: str = Field(max_length=64, description="informative only; provenance is the key")
    # stop: the supervisor ends the run (stop-on-pass, Ctrl-C, a fault); a tracker on another
    # host, which no signal of the supervisor's reaches, stops on it as on SIGINT
    kind: Literal["started", "stopped", "finished", "fault", "warning", "recovered", "counts", "stop"]
    t: float | None = Field(None, description="sim time [s], if known")
    detail: str = Field("", max_length=MAX_DETAIL)
    counts: dict[str, int] = Field(default_factory=dict, max_length=64)


class AgentConfig(Wire):
    """What the supervisor serves an agent on fleet/<run>/config/robot/<id>."""

    run: str
    id: str
    neighbours: list[str] = Field(description="robot ids this agent may see")
    law: Law
    avoidance: Avoidance
    speed: float = Field(gt=0, description="[m/s]")
    omega_max: float = Field(gt=0, description="[rad/s]")
    pose_hz: float = Field(gt=0)
    duration_s: float = Field(gt=0, description="the run's length: no pose is stamped later [s]")
    clock: Literal["lockstep", "realtime"]
    time_scale: float = Field(gt=0)
    tick_timeout_s: float = Field(gt=0)
    stale_s: float = Field(gt=0)
    derivative_window_s: float = Field(gt=0)
    transport: Literal["keys", "view"] = Field("keys", description="keys: own pose + one position key per "
                                               "neighbour; view: one message per tick on robot/<id>/view")
    sensing: bool = Field(False, description="neighbours by sight: those a view lists at each tick (switching), "
                                             "among neighbours")
    robots: int = Field(1, ge=1, description="robots in the run (a view lists at most robots - 1)")
    safety: Safety = Safety()
    radius: float = Field(0.0, ge=0, description="body radius [m]")
    arena: Arena | None = None
    latency_s: float = Field(0.0, ge=0, description="the command latency the safety margin covers [s]")


def agent_config_for(exp: Experiment, run: str, rid: str) -> AgentConfig:
    """The resolved per-robot config, from the experiment and its graph."""
    ids = exp.robots.id_list()
    g = exp.graph()
    k = ids.index(rid)
    return AgentConfig(run=run, id=rid, neighbours=[ids[j] for j in g.neighbours(k)], law=exp.law,
                       avoidance=exp.avoidance, speed=exp.robots.speed, omega_max=exp.robots.omega_max,
                       pose_hz=exp.tracker.pose_hz, duration_s=exp.duration_s, clock=exp.clock.mode, time_scale=exp.clock.time_scale,
                       tick_timeout_s=exp.clock.tick_timeout_s, stale_s=exp.agent.stale_s,
                       derivative_window_s=exp.agent.derivative_window_s, transport=exp.transport(),
                       sensing=exp.sensing is not None, robots=len(ids), safety=exp.safety,
                       radius=exp.robots.radius, arena=exp.arena, latency_s=exp.latency_s())


MODELS = {"pose": Pose, "position": Position, "view": View, "truth": Truth, "cmd": Cmd, "clock": Clock}


def encode(msg: Wire) -> bytes:
    return msg.model_dump_json().encode()


def _unique_keys(pairs):
    obj = {}
    for k, v in pairs:
        if k in obj:
            raise ValueError(f"duplicate key {k!r}")
        obj[k] = v
    return obj


def _no_constant(name):
    raise ValueError(f"{name} is not a JSON number")


def decode(model: type[Wire], payload: bytes | bytearray | memoryview, max_bytes: int | None = None) -> Wire:
    """Parse and validate a payload; MessageError on anything but one strict, finite JSON object
    of that model (too large, bad UTF-8 or JSON, duplicate keys, unknown fields, wrong types).

    Fast path: pydantic's own JSON parser, then a count of the document's keys against the keys
    the model took, which differs exactly when a key was repeated (the parser keeps the last) or
    a string holds a quote before a colon. On any doubt the reference path below decides, so the
    two accept the same payloads and the errors name the same things (decoding on the reference
    path alone was 45 % of an agent's Python time, docs/benchmarks.md)."""
    try:
        data = bytes(payload)
    except Exception:  # a payload object that will not give its bytes is malformed too
        raise MessageError(f"bad {model.__name__}: unreadable payload") from None
    limit = max_bytes or (MAX_EVENT_BYTES if model is Event else MAX_BYTES)
    if len(data) > limit:
        raise MessageError(f"bad {model.__name__}: {len(data)} bytes, more than {limit}")
    try:
        msg = model.model_validate_json(data)
    except ValidationError:
        pass
    except Exception:  # whatever the parser raises on hostile input is a malformed payload
        raise MessageError(f"bad {model.__name__}: unparseable payload") from None
    else:
        if _keys_in(data) == _keys_taken(msg):
            return msg
    try:
        return _decode_reference(model, data)
    except MessageError:
        raise
    except Exception as exc:  # RecursionError, MemoryError, a validator's bug: a drop, never a crash
        raise MessageError(f"bad {model.__name__}: {type(exc).__name__}") from None


_KEY_END = re.compile(rb'"\s*:')  # the end of an object key; in a string only after an escaped quote
_SPACED = re.compile(rb'"[ \t\n\r]')  # JSON whitespace after a quote: not our compact form


def _keys_in(data: bytes) -> int:
    """How many object keys a JSON document spells (as _KEY_END counts them). Compact JSON has
    no whitespace after a quote, and then counting the two bytes is 10x cheaper than the regex."""
    if _SPACED.search(data) is not None:
        return len(_KEY_END.findall(data))
    return data.count(b'":')


def _keys_taken(value) -> int:
    """How many object keys a validated value was built from (nested models, lists, dicts)."""
    if isinstance(value, BaseModel):
        taken = value.model_fields_set
        return len(taken) + sum(_keys_taken(getattr(value, f)) for f in _nesting(type(value)) if f in taken)
    if isinstance(value, (list, tuple)):
        kind = type(value[0]) if value else None
        if kind is not None and _flat_and_required(kind) and all(type(v) is kind for v in value):
            return len(value) * len(kind.model_fields)  # a View's seen: each entry has every field
        return sum(_keys_taken(v) for v in value)
    if isinstance(value, dict):
        return len(value) + sum(_keys_taken(v) for v in value.values())
    return 0


@functools.cache
def _flat_and_required(kind: type) -> bool:
    """A model whose every field is required and holds no objects: each instance took one key per field."""
    return (isinstance(kind, type) and issubclass(kind, BaseModel) and not _nesting(kind)
            and all(f.is_required() for f in kind.model_fields.values()))


@functools.cache
def _nesting(model: type[BaseModel]) -> tuple[str, ...]:
    """The fields of a model whose values can hold objects (models or dicts): the rest hold no keys."""
    def holds_objects(tp) -> bool:
        if isinstance(tp, type) and issubclass(tp, (BaseModel, dict)):
            return True
        return typing.get_origin(tp) is dict or any(holds_objects(a) for a in typing.get_args(tp))
    return tuple(name for name, f in model.model_fields.items() if holds_objects(f.annotation))


MAX_DEPTH = 8  # nesting of arrays and objects: the deepest model (an AgentConfig's law) needs 3
_STRING = re.compile(rb'"(?:[^"\\]|\\.)*"')
_NOT_BRACKET = bytes(b for b in range(256) if b not in b"[]{}")


def json_depth(data: bytes) -> int:
    """How deep a JSON text nests arrays and objects (brackets inside strings do not count);
    checked before json.loads, whose recursion a hostile document could exhaust."""
    brackets = _STRING.sub(b"", data).translate(None, _NOT_BRACKET)
    depth = deepest = 0
    for b in brackets:
        depth += 1 if b in b"[{" else -1
        if depth > deepest:
            deepest = depth
    return deepest


def loads_bounded(data: bytes, what: str, max_depth: int = MAX_DEPTH, **kw):
    """json.loads for untrusted bytes: MessageError (never another exception) on anything that
    is not JSON nested at most max_depth deep."""
    if json_depth(data) > max_depth:
        raise MessageError(f"bad {what}: nested deeper than {max_depth}")
    try:
        return json.loads(data, **kw)
    except (ValueError, UnicodeDecodeError) as exc:
        raise MessageError(f"bad {what}: not JSON: {str(exc)[:120]}") from None
    except Exception as exc:
        raise MessageError(f"bad {what}: {type(exc).__name__}") from None


def _decode_reference(model: type[Wire], data: bytes) -> Wire:
    obj = loads_bounded(data, model.__name__, object_pairs_hook=_unique_keys, parse_constant=_no_constant)
    if not isinstance(obj, dict):
        raise MessageError(f"bad {model.__name__}: expected a JSON object, got {type(obj).__name__}")
    try:
        return model.model_validate(obj)
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = ".".join(str(p) for p in err["loc"]) or "payload"
        raise MessageError(f"bad {model.__name__}: {loc}: {err['msg']}") from None


def model_for_topic(key: str) -> type[Wire] | None:
    """The model of a fleet key (None for keys without one, e.g. configs)."""
    try:
        p = parse(key)
    except BadKeyError:
        return None
    if p.is_events:
        return Event
    if p.kind == "robot":
        return MODELS.get(p.topic)
    return MODELS.get(p.kind)


def schema_for(model: type[BaseModel]) -> bytes:
    return json.dumps(model.model_json_schema(), sort_keys=True).encode()
