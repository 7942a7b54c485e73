"""MCAP files by the contract of docs/design.md, written (read back and recovered:
fleet.analysis.reading).

Channel topic = Zenoh key, message encoding json, schema encoding jsonschema from the
pydantic models; metadata ``fleet.config`` (keys ``json`` and ``version``); the experiment
YAML attached; the viewer channels /tf, /scene, /log (fleet.view) beside them. Written with
foxglove-sdk's MCAP writer (the same context feeds the live view).

Log time is simulation time on the run's own timeline: the wall time the file was opened plus
the sample's ``t`` (a 150 s experiment is 150 s long in any viewer). A sample without a usable
``t`` is placed at the latest tick the tracker's keys announced. The wall time of receipt is
kept too, batched on ``/fleet/receipts`` (``reading.iter_received`` pairs it back with each message).

Writing is crash-safe: zstd chunks, ``flush()`` at least every ``flush_s`` seconds, the file is
written as ``<name>.part`` and renamed by ``finish()``.
"""

from __future__ import annotations

import json
import os
import threading
import time
from pathlib import Path

import foxglove
from foxglove.mcap import MCAPWriteOptions

from fleet.errors import BadKeyError
from fleet.view.scan import scan_number
from fleet.view.viewer import VIEW_TOPICS, Viewer, ViewSpec, view_channel
from fleet.wire import keys
from fleet.wire.messages import model_for_topic, schema_for

RECEIPTS = "/fleet/receipts"
# zstd's level 1 ("fast"), not its default 3: 5 % less of the writer's CPU and no larger on a
# run's chunks (60 000 messages of n = 50: 8.62 MB against 8.75, docs/benchmarks.md)
ZSTD_LEVEL = 1
_RECEIPTS_SCHEMA = json.dumps({
    "title": "fleet.Receipts", "type": "object",
    "description": "wall time of receipt [ns since the epoch] of each message written since the last "
                   "flush, in write order; source_ns is the sample's Zenoh timestamp, when it had one",
    "properties": {"topic": {"type": "array", "items": {"type": "string"}},
                   "wall_ns": {"type": "array", "items": {"type": "integer"}},
                   "source_ns": {"type": "array", "items": {"type": ["integer", "null"]}}},
}).encode()
_CLOCK_TOPICS = {"truth", "pose", "position", "view"}  # tracker-only keys (ACL): they move the timeline


class _Route:
    """What one topic is, parsed once: its schema and its part in the timeline and the view."""

    __slots__ = ("channel", "log", "clock", "view", "name", "cdr")

    def __init__(self, channel, clock: bool, view: str | None, name: str | None, cdr: bool = False):
        self.channel, self.clock, self.view, self.name, self.cdr = channel, clock, view, name, cdr
        # Channel.log(bytes) forwards to base.log(bytes, log_time, sink): call it directly
        # (the recorder's hot path; the wrapper only dispatches on the payload's type)
        self.log = channel.base.log


class RecordingWriter:
    """Thread-safe MCAP writer with one channel per topic, created on first use."""

    def __init__(self, path, metadata: dict[str, str], attachments=(),
                 flush_s: float = 0.5, chunk_size: int = 256 * 1024, view: ViewSpec | None = None,
                 start_ns: int | None = None, max_t: float = 1e7, receipts: bool = True):
        self.path = Path(path)
        self.part = self.path.with_name(self.path.name + ".part")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if self.part.exists():
            self.part.unlink()
        self.context = foxglove.Context()
        self._writer = foxglove.open_mcap(self.part, context=self.context, writer_options=MCAPWriteOptions(
            chunk_size=chunk_size, profile="", compression_threads=0, compression_level=ZSTD_LEVEL))
        self._lock = threading.Lock()
        self._schemas: dict[str, foxglove.Schema] = {}
        self._routes: dict[str, _Route] = {}
        self._view_channels: dict[str, foxglove.Channel] = {}
        self.counts: dict[str, int] = {}
        self._flush_s = flush_s
        self._last_flush = time.monotonic()
        self._finished = False
        self.start_ns = time.time_ns() if start_ns is None else start_ns
        self._max_t = max_t
        self._now_t = 0.0
        self._rx: list[tuple[str, int, int | None]] = []  # receipts since the last flush
        self._receipts = None if not receipts else foxglove.Channel(RECEIPTS, schema=foxglove.Schema(
            name="fleet.Receipts", encoding="jsonschema", data=_RECEIPTS_SCHEMA), message_encoding="json",
            context=self.context)
        self.viewer = Viewer(view, self.context, self.start_ns) if view is not None else None
        self.viewer_errors = 0  # samples the viewer could not draw (they are recorded all the same)
        self._writer.write_metadata("fleet.config", metadata)
        for name, data, media_type in attachments:  # the experiment YAML, a custom law's source
            self._writer.attach(log_time=self.start_ns, create_time=time.time_ns(), name=name,
                                media_type=media_type, data=data)
        self.flush()

    def _ros2_route(self, topic: str, type_name: str, ros_topic: str) -> _Route:
        """A ROS 2 world's channel: the ROS topic, its ros2msg schema, CDR bytes as they came."""
        from fleet.wire.ros2msg import definition

        schema = self._schemas.get(type_name)
        if schema is None:
            try:
                data = definition(type_name).encode()
            except (FileNotFoundError, ValueError):
                data = b""  # no definition here: the bytes are kept all the same
            schema = self._schemas[type_name] = foxglove.Schema(name=type_name, encoding="ros2msg", data=data)
        channel = foxglove.Channel(ros_topic, schema=schema, message_encoding="cdr", context=self.context)
        r = self._routes[topic] = _Route(channel, False, None, None, cdr=True)
        self.counts[topic] = 0
        return r

    def _route(self, topic: str) -> _Route:
        r = self._routes.get(topic)
        if r is None:
            ros = keys.ros2_topic(topic)
            if ros is not None:
                return self._ros2_route(topic, *ros)
            model = model_for_topic(topic)
            sname = model.__name__ if model else "fleet.Raw"
            schema = self._schemas.get(sname)
            if schema is None:
                data = schema_for(model) if model else b'{"type": "object"}'
                schema = self._schemas[sname] = foxglove.Schema(name=sname, encoding="jsonschema", data=data)
            channel = foxglove.Channel(topic, schema=schema, message_encoding="json", context=self.context)
            try:
                p = keys.parse(topic)
            except BadKeyError:
                p = None
            clock = p is not None and (p.kind == "clock" or (p.kind == "robot" and p.topic in _CLOCK_TOPICS))
            view, name = None, None
            if p is not None and p.kind == "robot" and p.topic in ("truth", "pose", "view"):
                view, name = ("pose" if p.topic == "view" else p.topic), p.robot  # a view starts with the pose
            elif p is not None and p.is_events:
                view, name = "events", p.robot if p.kind == "robot" else p.kind
            r = self._routes[topic] = _Route(channel, clock, view, name)
            self.counts[topic] = 0
        return r

    def write(self, topic: str, payload: bytes, recv_ns: int | None = None, source_ns: int | None = None) -> None:
        """Record one message with its payload bytes as received, at its sim time."""
        if type(payload) is not bytes:
            payload = bytes(payload)
        with self._lock:
            if self._finished:
                return
            r = self._routes.get(topic) or self._route(topic)
            t = None if r.cdr else scan_number(payload)  # a ROS 2 message sits at the timeline's now
            if t is None or not 0.0 <= t <= self._max_t:
                t = self._now_t
            elif r.clock and t > self._now_t:
                self._now_t = t
            ns = self.start_ns + round(t * 1e9)
            r.log(payload, ns, None)
            self.counts[topic] += 1
            if self._receipts is not None:
                self._rx.append((topic, time.time_ns() if recv_ns is None else recv_ns, source_ns))
            if r.view is not None and self.viewer is not None:
                try:
                    if r.view == "truth":
                        self.viewer.on_truth(r.name, payload, ns)
                    elif r.view == "pose":
                        self.viewer.on_estimate(r.name, payload)
                    else:
                        self.viewer.on_event(r.name, payload, ns)
                except Exception:  # noqa: BLE001 - derived pictures must never stop the recording
                    self.viewer_errors += 1
            self._flush_if_due_locked()

    def write_view(self, index: int, payload: bytes, log_time: int) -> None:
        """Record one viewer message another process encoded (VIEW_TOPICS[index]), as given."""
        with self._lock:
            if self._finished:
                return
            topic = VIEW_TOPICS[index]
            channel = self._view_channels.get(topic)
            if channel is None:
                channel = self._view_channels[topic] = view_channel(topic, self.context)
            channel.log(payload, log_time=log_time)
            self._flush_if_due_locked()

    def note(self, name: str, kind: str, detail: str, t: float) -> None:
        """A line on /log that no events key carried (fleet sim's own start and end)."""
        with self._lock:
            if self.viewer is not None and not self._finished:
                self.viewer.on_event(name, json.dumps({"kind": kind, "detail": detail}).encode(),
                                     self.start_ns + round(t * 1e9))

    def _flush_locked(self) -> None:
        if self._rx:
            topic, wall, src = zip(*self._rx)
            body = json.dumps({"topic": topic, "wall_ns": wall, "source_ns": src})
            self._receipts.log(body.encode(), log_time=self.start_ns + round(self._now_t * 1e9))
            self._rx = []
        self._writer.flush()
        self._last_flush = time.monotonic()

    def _flush_if_due_locked(self) -> None:
        if time.monotonic() - self._last_flush >= self._flush_s:
            self._flush_locked()

    def flush_if_due(self) -> None:
        """flush() when the last flush is flush_s old (an idle writer's timer)."""
        with self._lock:
            if not self._finished:
                self._flush_if_due_locked()

    def flush(self) -> None:
        """Close the open chunk and push it to disk (bounds the loss if killed)."""
        with self._lock:
            if not self._finished:
                self._flush_locked()

    def finish(self) -> Path:
        """Write the summary and index, close, rename .part to the final name. Idempotent."""
        with self._lock:
            if not self._finished:
                if self.viewer is not None:
                    try:
                        self.viewer.emit()
                    except Exception:  # noqa: BLE001
                        self.viewer_errors += 1
                self._flush_locked()
                self._finished = True
                self._writer.close()
                fd = os.open(self.part, os.O_RDONLY)
                try:
                    os.fsync(fd)
                finally:
                    os.close(fd)
                os.replace(self.part, self.path)
        return self.path


def write_sim_result(result, path, yaml_text: bytes | None = None, live=None, pace: float | None = None) -> Path:
    """Record a fleet sim result: truth channels at sim time, fleet.config, the viewer channels.

    ``live`` (host, port) also serves them to Foxglove while writing; ``pace`` (sim seconds per
    wall second) then spreads the writing over the experiment's time so it can be watched."""
    from fleet.config_io import attachments, config_metadata
    from fleet.view.viewer import spec_for
    from fleet.wire import keys
    from fleet.wire.messages import Truth, encode

    exp = result.exp
    ids = exp.robots.id_list()
    meta = config_metadata(exp)
    if result.contacts is not None:  # fleet sim's own record, judged on every step (not only the samples)
        meta["sim_contacts"] = json.dumps(result.contacts)
    from fleet.analysis.summary import sim_law_failures

    if faults := sim_law_failures(result.counts):  # its custom law's faults, which no agent event records here
        meta["sim_law_faults"] = json.dumps(faults)
    w = RecordingWriter(path, meta, attachments(exp, yaml_text),
                        view=spec_for(exp), max_t=exp.duration_s + 1.0, receipts=False)
    w.note("sim", "started", f"fleet sim: {len(ids)} robots, {exp.topology.kind} graph, {exp.law.label}"
           f"{' + avoidance' if exp.avoidance.enabled else ''}, {exp.duration_s:g} s", 0.0)
    server = None
    if live is not None:
        from fleet.view.live import serve, stop

        server = serve(w.context, *live)
    try:
        topics = [keys.truth(exp.name, rid) for rid in ids]
        speed = exp.robots.speed
        wall0 = time.monotonic()
        for k, t in enumerate(result.t):
            if pace:
                time.sleep(max(0.0, wall0 + t / pace - time.monotonic()))  # a schedule, not a wait for state
            for i, topic in enumerate(topics):
                v = speed if result.v is None else float(result.v[k, i])  # the filter's or a stop's
                msg = Truth(t=float(t), x=float(result.xy[k, i, 0]), y=float(result.xy[k, i, 1]),
                            theta=float(result.theta[k, i]), v=v, omega=float(result.omega[k, i]))
                w.write(topic, encode(msg))
        counts = " ".join(f"{k}={v}" for k, v in sorted(result.counts.items()))
        w.note("sim", "finished", counts, float(result.t[-1]))
        return w.finish()
    finally:
        if server is not None and not stop(server):
            print("live view: a viewer did not let go; left behind", flush=True)
