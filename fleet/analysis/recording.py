"""MCAP files by the contract of docs/design.md: write, read back, recover.

Channel topic = Zenoh key, message encoding json, schema encoding jsonschema from the
pydantic models; metadata ``fleet.config`` (keys ``json`` and ``version``); the experiment
YAML attached; the viewer channels /tf, /scene, /log (fleet.view) beside them. Written with
foxglove-sdk's MCAP writer (the same context feeds the live view); read with mcap.

Log time is simulation time on the run's own timeline: the wall time the file was opened plus
the sample's ``t`` (a 150 s experiment is 150 s long in any viewer). A sample without a usable
``t`` is placed at the latest tick the tracker's keys announced. The wall time of receipt is
kept too, batched on ``/fleet/receipts`` (``iter_received`` pairs it back with each message).

Writing is crash-safe: zstd chunks, ``flush()`` at least every ``flush_s`` seconds, the file is
written as ``<name>.part`` and renamed by ``finish()``.
"""

from __future__ import annotations

import json
import os
import threading
import time
from collections import defaultdict, deque
from pathlib import Path

import foxglove
from foxglove.mcap import MCAPWriteOptions
from mcap.reader import make_reader

from fleet.errors import KeyError_, RecordingError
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

    def __init__(self, path, metadata: dict[str, str], attachment: tuple[str, bytes] | None = None,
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
        if attachment is not None:
            name, data = attachment
            now = time.time_ns()
            self._writer.attach(log_time=self.start_ns, create_time=now, name=name,
                                media_type="application/yaml", data=data)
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
            except KeyError_:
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
    from fleet.config_io import config_metadata
    from fleet.view.viewer import spec_for
    from fleet.wire import keys
    from fleet.wire.messages import Truth, encode

    exp = result.exp
    ids = exp.robots.id_list()
    meta = config_metadata(exp)
    if result.contacts is not None:  # fleet sim's own record, judged on every step (not only the samples)
        meta["sim_contacts"] = json.dumps(result.contacts)
    w = RecordingWriter(path, meta, ("experiment.yaml", yaml_text) if yaml_text else None,
                        view=spec_for(exp), max_t=exp.duration_s + 1.0, receipts=False)
    w.note("sim", "started", f"fleet sim: {len(ids)} robots, {exp.topology.kind} graph, {exp.law.name}"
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


def _iter_raw(path):
    """(channel topic, log time ns, payload) of every intact message, in file order, tolerating
    damage.

    The file is streamed record by record (never through its index: mcap's indexed reader
    gave up on a damaged chunk before its first message, and with it the intact chunks
    before and after), with fleet.analysis.mcap_stream (mcap's StreamReader parsed every
    message and index field by field, 85 % of an analysis): a chunk that fails its CRC or
    does not parse is skipped and the next one read, a cut-short file is read up to the cut.
    Channels come from the summary when it is readable (a damaged chunk may hold the
    definition of a channel later chunks use), else as they appear.
    """
    from fleet.analysis import mcap_stream as ms

    with open(path, "rb") as f:
        topics = ms.summary_channels(f) or {}
        f.seek(0)
        try:
            for op, _pos, body in ms.records(f, frozenset({ms.CHANNEL, ms.MESSAGE, ms.CHUNK})):
                if body is None:  # a record the analysis does not read
                    continue
                if op == ms.CHUNK:
                    try:
                        inner = ms.chunk(body)
                    except ms.Damaged:  # a damaged chunk (wholeness says which): the next one
                        continue
                elif op == ms.CHANNEL:
                    inner = ((ms.CHANNEL, ms.parse(op, body)),)
                else:
                    inner = ((ms.MESSAGE, *ms.message(body)),)
                for r in inner:
                    if r[0] == ms.CHANNEL:
                        topics.setdefault(r[1].id, r[1].topic)
                    elif r[1] in topics:
                        yield topics[r[1]], r[2], r[3]
        except Exception:  # noqa: BLE001 - the stream ends at the cut, a record that does not parse (Cut,
            return  # Damaged), or whatever else a hostile file makes of the reader


def read_metadata(path) -> dict[str, str]:
    """The fleet.config metadata record (works on truncated files too)."""
    from fleet.analysis import mcap_stream as ms

    with open(path, "rb") as f:
        got = ms.summary_metadata(f, "fleet.config")
        if got is not None:
            return got
        try:
            for rec in make_reader(f).iter_metadata():
                if rec.name == "fleet.config":
                    return dict(rec.metadata)
        except Exception:  # noqa: BLE001
            pass
    from mcap.records import Metadata

    with open(path, "rb") as f:
        try:
            for rec in _records(f):
                if isinstance(rec, Metadata) and rec.name == "fleet.config":
                    return dict(rec.metadata)
        except Exception:  # noqa: BLE001
            pass
    raise RecordingError(f"{path}: no fleet.config metadata record")


def _records(f, chunks: bool = False):
    from mcap.stream_reader import StreamReader

    yield from StreamReader(f, skip_magic=False, emit_chunks=chunks).records


def iter_messages(path, viewer: bool = False):
    """Yield (topic, log_time_ns, payload bytes) of every intact message, in file order:
    the recorded Zenoh keys only, unless ``viewer`` (then /tf, /scene, /log and receipts too)."""
    for topic, log_time, data in _iter_raw(path):
        if viewer or not topic.startswith("/"):
            yield topic, log_time, data


def iter_received(path):
    """Yield (topic, sim log_time_ns, receipt wall ns, payload) of every recorded message, in
    write order, pairing each with its entry on /fleet/receipts (wall ns None past the last)."""
    msgs: dict[str, deque] = defaultdict(deque)
    receipts: list[tuple[str, int]] = []
    order: list[str] = []
    from fleet.errors import MessageError
    from fleet.wire.messages import loads_bounded

    for topic, log_time, data in _iter_raw(path):
        if topic == RECEIPTS:
            try:  # bounded, as every JSON read from a file: a hostile batch is skipped
                r = loads_bounded(data, "receipts", max_depth=3)
                receipts += zip(r["topic"], r["wall_ns"])
            except (MessageError, KeyError, TypeError):
                continue
        elif not topic.startswith("/"):
            msgs[topic].append((log_time, data))
            order.append(topic)
    for topic, wall in receipts:
        if msgs[topic]:
            log, data = msgs[topic].popleft()
            yield topic, log, wall, data
    for topic in order:  # written after the last receipts batch (a killed writer)
        if msgs[topic]:
            log, data = msgs[topic].popleft()
            yield topic, log, None, data


def recover(src, dst) -> dict:
    """Re-write every intact record of a (possibly truncated) MCAP into a valid, indexed file."""
    from mcap.writer import CompressionType, Writer

    src, dst = Path(src), Path(dst)
    if not src.is_file():
        raise RecordingError(f"{src}: no such recording")
    if dst.exists() and dst.resolve() == src.resolve():
        raise RecordingError(f"--out {dst}: is the file being recovered; write the recovery to another file")
    counts = {"messages": 0, "channels": 0, "metadata": 0, "attachments": 0}
    # through a temporary file beside dst, renamed at the end: a failed recovery leaves no half file
    tmp = dst.with_name(f".{dst.name}.recovering")
    try:
        out = open(tmp, "wb")
    except OSError as exc:
        raise RecordingError(f"--out {dst}: cannot write there: {exc.strerror}") from None
    try:
        with out:
            _copy_records(src, Writer(out, compression=CompressionType.ZSTD), counts)
        if counts["messages"] == 0 and counts["metadata"] == 0:
            raise RecordingError(f"{src}: nothing intact to recover")
        os.replace(tmp, dst)
    except OSError as exc:
        raise RecordingError(f"--out {dst}: could not write the recovery: {exc.strerror}") from None
    finally:
        tmp.unlink(missing_ok=True)  # gone already when renamed
    return counts


def _copy_records(src: Path, w, counts: dict) -> None:
    from mcap.records import Attachment, Channel, Message, Metadata, Schema

    w.start(profile="", library="fleet recover")  # once: a second start writes the magic and header again
    schema_map: dict[int, int] = {}
    schemas: dict[int, Schema] = {}
    chan_map: dict[int, int] = {}
    with open(src, "rb") as f:
        try:
            for rec in _records(f):
                if isinstance(rec, Schema):
                    schemas[rec.id] = rec
                elif isinstance(rec, Channel):
                    if rec.id in chan_map:
                        continue
                    sid = 0
                    if rec.schema_id in schemas:
                        if rec.schema_id not in schema_map:
                            s = schemas[rec.schema_id]
                            schema_map[rec.schema_id] = w.register_schema(s.name, s.encoding, s.data)
                        sid = schema_map[rec.schema_id]
                    chan_map[rec.id] = w.register_channel(rec.topic, rec.message_encoding, sid, dict(rec.metadata))
                    counts["channels"] += 1
                elif isinstance(rec, Message) and rec.channel_id in chan_map:
                    w.add_message(chan_map[rec.channel_id], rec.log_time, rec.data, rec.publish_time, rec.sequence)
                    counts["messages"] += 1
                elif isinstance(rec, Metadata):
                    w.add_metadata(rec.name, dict(rec.metadata))
                    counts["metadata"] += 1
                elif isinstance(rec, Attachment):
                    w.add_attachment(rec.create_time, rec.log_time, rec.name, rec.media_type, rec.data)
                    counts["attachments"] += 1
        except Exception:  # noqa: BLE001 - the stream ends where the file was cut
            pass
    w.finish()
