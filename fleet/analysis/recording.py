"""MCAP files by the contract of DESIGN.md: write, read back, recover.

Channel topic = Zenoh key, message encoding json, schema encoding jsonschema from the
pydantic models; metadata ``fleet.config`` (keys ``json`` and ``version``); the experiment
YAML attached. Writing is crash-safe: zstd chunks, ``flush()`` at least every
``flush_s`` seconds, the file is written as ``<name>.part`` and renamed by ``finish()``.
"""

from __future__ import annotations

import os
import threading
import time
from pathlib import Path

from mcap.reader import NonSeekingReader, make_reader
from mcap.writer import CompressionType, Writer

from fleet.errors import RecordingError
from fleet.wire.messages import model_for_topic, schema_for


class RecordingWriter:
    """Thread-safe MCAP writer with one channel per topic, created on first use."""

    def __init__(self, path, metadata: dict[str, str], attachment: tuple[str, bytes] | None = None,
                 flush_s: float = 0.5, chunk_size: int = 256 * 1024):
        self.path = Path(path)
        self.part = self.path.with_name(self.path.name + ".part")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.part, "wb")
        self._writer = Writer(self._file, compression=CompressionType.ZSTD, chunk_size=chunk_size)
        self._writer.start(profile="", library="fleet")
        self._lock = threading.Lock()
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self.counts: dict[str, int] = {}
        self._flush_s = flush_s
        self._last_flush = time.monotonic()
        self._finished = False
        self._writer.add_metadata("fleet.config", metadata)
        if attachment is not None:
            name, data = attachment
            now = time.time_ns()
            self._writer.add_attachment(now, now, name, "application/yaml", data)
        self.flush()

    def _channel(self, topic: str) -> int:
        cid = self._channels.get(topic)
        if cid is None:
            model = model_for_topic(topic)
            sname = model.__name__ if model else "fleet.Raw"
            sid = self._schemas.get(sname)
            if sid is None:
                data = schema_for(model) if model else b'{"type": "object"}'
                sid = self._writer.register_schema(name=sname, encoding="jsonschema", data=data)
                self._schemas[sname] = sid
            cid = self._writer.register_channel(topic=topic, message_encoding="json", schema_id=sid)
            self._channels[topic] = cid
            self.counts[topic] = 0
        return cid

    def write(self, topic: str, payload: bytes, log_time_ns: int, publish_time_ns: int | None = None) -> None:
        """Record one message with its payload bytes as received."""
        with self._lock:
            if self._finished:
                return
            cid = self._channel(topic)
            self._writer.add_message(cid, log_time=log_time_ns, data=bytes(payload),
                                     publish_time=publish_time_ns if publish_time_ns is not None else log_time_ns)
            self.counts[topic] += 1
            if time.monotonic() - self._last_flush >= self._flush_s:
                self._flush_locked()

    def _flush_locked(self) -> None:
        self._writer.flush()
        self._file.flush()
        self._last_flush = time.monotonic()

    def flush(self) -> None:
        """Close the open chunk and push it to disk (bounds the loss if killed)."""
        with self._lock:
            if not self._finished:
                self._flush_locked()

    def finish(self) -> Path:
        """Write the summary and index, close, rename .part to the final name. Idempotent."""
        with self._lock:
            if not self._finished:
                self._finished = True
                self._writer.finish()
                self._file.flush()
                os.fsync(self._file.fileno())
                self._file.close()
                os.replace(self.part, self.path)
        return self.path


def write_sim_result(result, path, yaml_text: bytes | None = None) -> Path:
    """Record a fleet sim result: truth channels (sim time as log time) and fleet.config."""
    from fleet.wire import keys
    from fleet.config import config_metadata
    from fleet.wire.messages import Truth, encode

    exp = result.exp
    ids = exp.robots.id_list()
    run = exp.name
    w = RecordingWriter(path, config_metadata(exp), ("experiment.yaml", yaml_text) if yaml_text else None)
    topics = [keys.truth(run, rid) for rid in ids]
    speed = exp.robots.speed
    for k, t in enumerate(result.t):
        t_ns = int(round(t * 1e9))
        for i, topic in enumerate(topics):
            msg = Truth(t=float(t), x=float(result.xy[k, i, 0]), y=float(result.xy[k, i, 1]),
                        theta=float(result.theta[k, i]), v=speed, omega=float(result.omega[k, i]))
            w.write(topic, encode(msg), t_ns)
    return w.finish()


def _iter_raw(path):
    """(channel topic, message) of every intact message, tolerating a cut-short file.

    A finished file is read through its index; one without a readable summary (killed
    writer) is streamed record by record up to the cut.
    """
    with open(path, "rb") as f:
        try:
            reader = make_reader(f)
            summary = reader.get_summary()
        except Exception:  # noqa: BLE001 - a truncated file fails with many error types
            summary = None
        if summary is not None:
            for _s, c, m in reader.iter_messages(log_time_order=False):
                yield c.topic, m
            return
    with open(path, "rb") as f:
        reader = NonSeekingReader(f)
        try:
            for _s, c, m in reader.iter_messages(log_time_order=False):
                yield c.topic, m
        except Exception:  # noqa: BLE001 - the stream ends at the cut
            return


def read_metadata(path) -> dict[str, str]:
    """The fleet.config metadata record (works on truncated files too)."""
    with open(path, "rb") as f:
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


def _records(f):
    from mcap.stream_reader import StreamReader

    yield from StreamReader(f, skip_magic=False, emit_chunks=False).records


def iter_messages(path):
    """Yield (topic, log_time_ns, payload bytes) of every intact message, in file order."""
    for topic, m in _iter_raw(path):
        yield topic, m.log_time, m.data


def recover(src, dst) -> dict:
    """Re-write every intact record of a (possibly truncated) MCAP into a valid, indexed file."""
    from mcap.records import Attachment, Channel, Message, Metadata, Schema

    src, dst = Path(src), Path(dst)
    counts = {"messages": 0, "channels": 0, "metadata": 0, "attachments": 0}
    out = open(dst, "wb")
    w = Writer(out, compression=CompressionType.ZSTD)
    w.start(profile="", library="fleet recover")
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
    out.close()
    if counts["messages"] == 0 and counts["metadata"] == 0:
        raise RecordingError(f"{src}: nothing intact to recover")
    return counts
