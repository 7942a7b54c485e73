"""Is a recording whole? (pure reading: bytes in, a verdict on the file out)

A file the analysis may judge a run on ends with its summary and footer, every chunk's CRC
matches its records, and the summary's statistics count the messages the chunks hold. A file
cut short (a full disk, a killed copy) has no footer; one damaged in the middle fails a CRC
or parses into garbage. Either is analysed as far as it goes and never PASSES
(fleet.analysis.report). Whether the run itself was recorded to its end (the truth's span
against the run's own end) is report.integrity's to say.
"""

from __future__ import annotations

import os
import zlib
from collections import Counter

from fleet.analysis import mcap_stream

WHOLE, INCOMPLETE, DAMAGED = "whole", "incomplete", "damaged"
# the records the verdict on a file reads; the rest (indexes, metadata, attachments) are under its CRCs
_READ = frozenset({mcap_stream.CHUNK, mcap_stream.MESSAGE, mcap_stream.STATISTICS, mcap_stream.DATA_END,
                   mcap_stream.FOOTER})


def _bytes(n: int) -> str:
    return f"{n:,}".replace(",", " ")


def file_state(path) -> dict:
    """{'state': whole | incomplete | damaged, 'detail': why, 'size': bytes, 'messages': read}."""
    ms = mcap_stream
    size = os.path.getsize(path)
    counts: Counter = Counter()
    stats = footer = None
    data_end = footer_at = None  # where the DataEnd and Footer records start
    pos = 8  # after the leading magic
    with open(path, "rb") as f:
        try:
            for op, pos, body in ms.records(f, _READ):
                if op == ms.CHUNK:
                    try:
                        inner = ms.chunk(body)
                    except ms.Damaged:  # a CRC mismatch, or records that do not parse
                        return _state(DAMAGED, f"chunk at byte {_bytes(pos)} fails its CRC", size, counts)
                    counts.update(r[1] for r in inner if r[0] == ms.MESSAGE)
                elif op == ms.MESSAGE:
                    counts[ms.message(body)[0]] += 1
                elif op == ms.STATISTICS:
                    stats = ms.parse(op, body)
                elif op == ms.DATA_END:
                    data_end = (pos, ms.parse(op, body).data_section_crc)
                elif op == ms.FOOTER:
                    footer, footer_at = ms.parse(op, body), pos
        except ms.Cut:  # a record runs past the last byte: a cut
            return _state(INCOMPLETE, f"the file ends at byte {_bytes(size)} without its summary (cut short)",
                          size, counts)
        except ms.Damaged as exc:
            at = pos if exc.at is None else exc.at
            return _state(DAMAGED, f"unreadable record at byte {_bytes(at)} ({exc})", size, counts)
        except Exception as exc:  # noqa: BLE001 - a backstop: no file may raise past the verdict
            return _state(DAMAGED, f"unreadable record at byte {_bytes(pos)} ({type(exc).__name__})", size, counts)
    if footer is None:
        return _state(INCOMPLETE, f"the file ends at byte {_bytes(size)} without its summary (cut short)", size, counts)
    if stats is None:
        return _state(INCOMPLETE, "the file has no statistics record: its summary is missing", size, counts)
    bad = _crc_mismatch(path, data_end, footer, footer_at)
    if bad:
        return _state(DAMAGED, bad, size, counts)
    read = sum(counts.values())
    if stats.message_count != read or any(stats.channel_message_counts.get(c, 0) != n for c, n in counts.items()):
        return _state(DAMAGED, f"its summary counts {stats.message_count} messages, the chunks hold {read}",
                      size, counts)
    return _state(WHOLE, "", size, counts)


def _crc(f, start: int, end: int) -> int:
    f.seek(start)
    crc, left = 0, end - start
    while left > 0:
        block = f.read(min(left, 1 << 20))
        if not block:
            break
        crc, left = zlib.crc32(block, crc), left - len(block)
    return crc


def _crc_mismatch(path, data_end, footer, footer_at) -> str:
    """The data section's CRC (everything before DataEnd: metadata, attachments, chunks and
    their indexes) and the summary's (its records and the footer's offsets), where the writer
    set them (0: not computed); '' when they match."""
    with open(path, "rb") as f:
        if data_end is not None and data_end[1] and _crc(f, 0, data_end[0]) != data_end[1]:
            return "its data section fails its CRC (a byte changed outside the chunks' records)"
        if footer.summary_crc and footer.summary_start:
            end = footer_at + 1 + 8 + 8 + 8  # opcode, length, summary_start, summary_offset_start
            if _crc(f, footer.summary_start, end) != footer.summary_crc:
                return f"its summary at byte {_bytes(footer.summary_start)} fails its CRC"
    return ""


def _state(state: str, detail: str, size: int, counts: Counter) -> dict:
    return {"state": state, "detail": detail, "size": size, "messages": sum(counts.values())}
