"""MCAP files read back, and recovered: every intact message of a recording, whole, cut short
or damaged (fleet.analysis.mcap_stream frames the records), its fleet.config metadata, the
receipts paired back with the messages, and a cut file re-written whole. The writing side is
fleet.analysis.recording."""

from __future__ import annotations

import os
from collections import defaultdict, deque
from pathlib import Path

from mcap.reader import make_reader

from fleet.analysis.recording import RECEIPTS
from fleet.errors import RecordingError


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


def read_attachments(path, limit: int = 16 << 20) -> dict[str, bytes]:
    """The file's attachments by name (the experiment YAML, a custom law's source), read as a
    stream: they come before the first message, so a file cut short still has them."""
    from mcap.records import Attachment, Chunk

    out: dict[str, bytes] = {}
    with open(path, "rb") as f:
        try:
            for rec in _records(f, chunks=True):
                if isinstance(rec, Attachment) and len(rec.data) <= limit:
                    out[rec.name] = bytes(rec.data)
                elif isinstance(rec, Chunk) and out:
                    break  # fleet writes them all before its first chunk
        except Exception:  # noqa: BLE001 - a damaged file: what was read before the damage
            pass
    return out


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
