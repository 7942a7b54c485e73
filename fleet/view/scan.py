"""Numbers read out of compact JSON payloads without parsing them (the recorder's hot path)."""

from __future__ import annotations

import math


def scan_number(payload: bytes, field: bytes = b'"t":') -> float | None:
    """A top-level number of a compact JSON payload, cheaply (no full parse): the text after
    ``field`` up to the next comma. None if absent, not a number, or not finite."""
    i = payload.find(field)
    if i < 0:
        return None
    end = payload.find(b",", i)
    try:
        v = float(payload[i + len(field):end] if end > 0 else payload[i + len(field):].rstrip(b"} \t\r\n"))
    except ValueError:
        return None
    return v if v == v and abs(v) != math.inf else None
