"""An MCAP file's records, streamed with only what the analysis reads parsed (pure reading).

mcap's StreamReader parses every record in Python a field at a time, every message and every
message index: ~85 % of analysing a recording (an n = 50 run of 1 001 ticks, 153 000
messages: 5.8 s of CPU). Here records are framed with struct on whole buffers; a chunk is
decompressed and its CRC checked as mcap does, and its messages cut out of the buffer as
(channel, log time, payload). Records the analysis does not read (message and chunk indexes,
attachments, metadata) are skipped by their length: their bytes are under the data section's
and the summary's CRCs, which fleet.analysis.wholeness checks. Channels, schemas and the
summary's records are parsed with mcap's own classes.

A record that runs past the file's last byte raises Cut (a file cut short); one that does
not parse, a bad magic, or a chunk that fails its CRC raises Damaged.
"""

from __future__ import annotations

import struct
import zlib
from io import BytesIO
from typing import BinaryIO, Iterator

MAGIC = b"\x89MCAP0\r\n"
HEADER, FOOTER, SCHEMA, CHANNEL, MESSAGE, CHUNK = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
STATISTICS, METADATA, METADATA_INDEX, DATA_END = 0x0B, 0x0C, 0x0D, 0x0F
_HEAD = struct.Struct("<BQ")  # a record's opcode and length
_MESSAGE = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time (then the payload)
_CHUNK = struct.Struct("<QQQI")  # start and end time, uncompressed size and CRC (then compression, records)
_FOOTER = struct.Struct("<QQI")  # summary start, summary offset start, summary CRC


class Cut(Exception):
    """A record runs past the last byte of the file."""


class Damaged(Exception):
    """A record that does not parse, a bad magic, or a chunk that fails its CRC (at: the
    record's first byte, where the stream knows it)."""

    def __init__(self, what: str, at: int | None = None):
        super().__init__(what)
        self.at = at


def records(f: BinaryIO, read: frozenset[int]) -> Iterator[tuple[int, int, bytes | None]]:
    """(opcode, start byte, body) of each top-level record from the leading magic to the footer
    and the trailing magic; body is None for an opcode not in ``read`` (skipped unread)."""
    if _exactly(f, 8) != MAGIC:
        raise Damaged("not an MCAP file (bad magic)", 0)
    size = f.seek(0, 2)
    pos = f.seek(8)
    while True:
        op, length = _HEAD.unpack(_exactly(f, _HEAD.size))
        if length > size:  # no cut of this file makes a record longer than the file: a damaged length
            raise Damaged(f"it claims {length} bytes, more than the file", pos)
        if pos + _HEAD.size + length > size:
            raise Cut(f"a record at byte {pos} runs past the end")
        if op in read:
            yield op, pos, _exactly(f, length)
        else:
            f.seek(length, 1)
            yield op, pos, None
        pos += _HEAD.size + length
        if op == FOOTER:
            if _exactly(f, 8) != MAGIC:
                raise Damaged("bad magic after the footer", pos)  # pos: past the footer now
            return


def message(body: bytes) -> tuple[int, int, bytes]:
    """(channel id, log time, payload) of a Message record's body."""
    if len(body) < _MESSAGE.size:
        raise Damaged("a message record shorter than its header")
    cid, _seq, log_time, _pub = _MESSAGE.unpack_from(body)
    return cid, log_time, body[_MESSAGE.size:]


def chunk(body: bytes) -> list[tuple]:
    """The records of a Chunk's body, its CRC checked (where the writer set it): messages as
    (MESSAGE, channel id, log time, payload), channels as (CHANNEL, mcap Channel); schemas are
    parsed (a chunk whose records do not parse is damaged) and dropped."""
    from mcap.data_stream import ReadDataStream
    from mcap.records import Channel, Schema

    try:
        _t0, _t1, size, crc = _CHUNK.unpack_from(body)
        at = _CHUNK.size
        (n,) = struct.unpack_from("<I", body, at)
        compression = body[at + 4:at + 4 + n].decode()
        at += 4 + n
        (n,) = struct.unpack_from("<Q", body, at)
        packed = body[at + 8:at + 8 + n]
        if len(packed) != n:
            raise Damaged("a chunk's records run past the chunk")
        data = _decompress(compression, packed, size)
    except Damaged:
        raise
    except Exception as exc:  # noqa: BLE001 - struct, UTF-8 and the codecs' own errors
        raise Damaged(f"a chunk that does not parse ({type(exc).__name__})") from None
    if crc and zlib.crc32(data) != crc:
        raise Damaged("a chunk fails its CRC")
    out: list[tuple] = []
    pos, end = 0, len(data)
    unpack_head, unpack_msg, head, msg = _HEAD.unpack_from, _MESSAGE.unpack_from, _HEAD.size, _MESSAGE.size
    while pos < end:
        if pos + head > end:
            raise Damaged("a record header cut inside a chunk")
        op, length = unpack_head(data, pos)
        start, pos = pos + head, pos + head + length
        if pos > end:
            raise Damaged("a record runs past its chunk")
        if op == MESSAGE:
            if length < msg:
                raise Damaged("a message record shorter than its header")
            cid, _seq, log_time, _pub = unpack_msg(data, start)
            out.append((MESSAGE, cid, log_time, data[start + msg:pos]))
        elif op in (CHANNEL, SCHEMA):
            stream = ReadDataStream(BytesIO(data[start:pos]))
            try:
                rec = (Channel if op == CHANNEL else Schema).read(stream)
            except Exception as exc:  # noqa: BLE001 - mcap's errors vary with the damage
                raise Damaged(f"a record that does not parse ({type(exc).__name__})") from None
            if op == CHANNEL:
                out.append((CHANNEL, rec))
    return out


def summary_records(f: BinaryIO, ops: frozenset[int]) -> list[tuple[int, bytes]] | None:
    """(opcode, body) of the summary section's records with an opcode in ops, in order; None
    without a readable summary (a cut file). mcap's get_summary parses every chunk index too
    (1 522 of them at n = 50: 0.33 s, once for the channels and once for the metadata)."""
    try:
        size = f.seek(0, 2)
        footer_at = size - 8 - _HEAD.size - _FOOTER.size
        if footer_at < 8:
            return None
        f.seek(footer_at)
        raw = _exactly(f, _HEAD.size + _FOOTER.size + 8)
        op, length = _HEAD.unpack_from(raw)
        if raw[-8:] != MAGIC or op != FOOTER or length != _FOOTER.size:
            return None
        start, _offsets, _crc = _FOOTER.unpack_from(raw, _HEAD.size)
        if not 8 <= start <= footer_at:
            return None
        out: list[tuple[int, bytes]] = []
        f.seek(start)
        while start < footer_at:
            op, length = _HEAD.unpack(_exactly(f, _HEAD.size))
            if start + _HEAD.size + length > footer_at:
                return None
            if op in ops:
                out.append((op, _exactly(f, length)))
            else:
                f.seek(length, 1)
            start += _HEAD.size + length
        return out
    except (Cut, struct.error):
        return None


def summary_channels(f: BinaryIO) -> dict[int, str] | None:
    """Channel id -> topic from the file's summary, None without a readable one."""
    got = summary_records(f, frozenset({CHANNEL}))
    try:
        return None if got is None else {ch.id: ch.topic for ch in (parse(op, body) for op, body in got)}
    except Damaged:
        return None


def summary_metadata(f: BinaryIO, name: str) -> dict[str, str] | None:
    """The metadata record called name, found through the summary's metadata index; None if
    the file has no readable summary or no such record (then stream the file for it)."""
    from mcap.data_stream import ReadDataStream
    from mcap.records import Metadata, MetadataIndex

    for _op, body in summary_records(f, frozenset({METADATA_INDEX})) or ():
        try:
            index = MetadataIndex.read(ReadDataStream(BytesIO(body)))
            if index.name != name:
                continue
            f.seek(index.offset)
            op, length = _HEAD.unpack(_exactly(f, _HEAD.size))
            if op != METADATA or _HEAD.size + length != index.length:
                return None
            rec = Metadata.read(ReadDataStream(BytesIO(_exactly(f, length))))
        except Exception:  # noqa: BLE001 - a damaged index or record: the caller streams the file
            return None
        return dict(rec.metadata) if rec.name == name else None
    return None


def parse(op: int, body: bytes):
    """A top-level record's body with mcap's own class (Channel, Statistics, DataEnd, Footer, ...)."""
    from mcap.data_stream import ReadDataStream
    from mcap.records import Channel, DataEnd, Footer, Statistics

    kind = {CHANNEL: Channel, STATISTICS: Statistics, DATA_END: DataEnd, FOOTER: Footer}[op]
    try:
        return kind.read(ReadDataStream(BytesIO(body)))
    except Exception as exc:  # noqa: BLE001 - a record shorter than its fields, or garbage in them
        raise Damaged(f"a {kind.__name__} record that does not parse ({type(exc).__name__})") from None


def _decompress(compression: str, packed: bytes, size: int) -> bytes:
    if compression == "zstd":
        import zstandard

        return zstandard.decompress(packed, size)
    if compression == "lz4":
        import lz4.frame

        return lz4.frame.decompress(packed)
    if compression == "":
        return packed
    raise ValueError(f"unknown compression {compression!r}")


def _exactly(f: BinaryIO, n: int) -> bytes:
    data = f.read(n)
    if len(data) < n:
        raise Cut(f"the file ends inside a record (at byte {f.tell()})")
    return data
