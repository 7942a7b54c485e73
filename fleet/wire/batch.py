"""A tracker tick's payloads encoded together: the same bytes as ``encode(Model(...))`` of each
message, from one call of pydantic's JSON serializer for every float of the tick.

Building and dumping a model per message cost the tracker ~16 us a robot a tick (truth, view
head, its Seen entry; 0.8 ms a tick at n = 50). Here the floats go through ``to_json`` once
(the serializer model_dump_json uses, so each number is spelled as the models spell it) and
the payloads are spliced from the fields' names in the models' order. A property test
(tests/property/test_properties.py) pins every payload to its model's own encoding, byte for
byte. Non-finite values are refused, as the models refuse them.
"""

from __future__ import annotations

from pydantic_core import to_json

from fleet.wire.messages import VERSION, Pose, Position, Seen, Truth, View, seen_bytes


def _heads(model, names: list[str]) -> list[bytes]:
    """The bytes before each field's value in the model's JSON: its fields in their order."""
    order = [n for n in model.model_fields if n != "ver"]
    if order != names:  # a field added to a model must be written here too
        raise ValueError(f"fleet.wire.batch: {model.__name__} has fields {order}, not {names}")
    return [b'{"ver":%d,"%s":' % (VERSION, names[0].encode())] + [b',"%s":' % n.encode() for n in names[1:]]


_TRUTH = _heads(Truth, ["t", "x", "y", "theta", "v", "omega"])
_POSE = _heads(Pose, ["seq", "t", "x", "y", "theta", "cov"])
_POSITION = _heads(Position, ["seq", "t", "x", "y"])
_VIEW = _heads(View, ["seq", "t", "x", "y", "theta", "cov", "seen", "near"])


def floats(values: list[float]) -> list[bytes]:
    """Each value as the models' JSON spells it. ValueError on NaN or an infinity."""
    if not values:
        return []
    blob = to_json(values, inf_nan_mode="null")
    if b"null" in blob:  # a non-finite float, written as null here; the models refuse them
        raise ValueError("a non-finite float in a tick's payloads")
    return blob[1:-1].split(b",")


def _splice(heads: list[bytes], values: list[bytes]) -> bytes:
    return b"".join([h + v for h, v in zip(heads, values)]) + b"}"


def truth(t: bytes, fields: list[bytes]) -> bytes:
    """encode(Truth(t, x, y, theta, v, omega)) from the encoded t and the five others."""
    return _splice(_TRUTH, [t, *fields])


def position(seq: bytes, t: bytes, x: bytes, y: bytes) -> bytes:
    return _splice(_POSITION, [seq, t, x, y])


def pose(seq: bytes, t: bytes, xyth: list[bytes], cov: list[bytes]) -> bytes:
    """encode(Pose(seq, t, x, y, theta, cov)), cov its 9 encoded floats."""
    return _splice(_POSE, [seq, t, *xyth, b"[" + b",".join(cov) + b"]"])


def view(seq: bytes, t: bytes, xyth: list[bytes], cov: list[bytes], seen: list[bytes], near=()) -> bytes:
    """encode(View(...)) whose seen and near are Seen entries already encoded (seen_entry)."""
    return _splice(_VIEW, [seq, t, *xyth, b"[" + b",".join(cov) + b"]",
                           b"[" + b",".join(seen) + b"]", b"[" + b",".join(near) + b"]"])


def seen_head(rid: str) -> bytes:
    """The bytes of a Seen entry before its x (the id checked by its model, once)."""
    full = seen_bytes(Seen(id=rid, x=0.0, y=0.0))
    return full[:full.index(b'"x":')]


def seen_entry(head: bytes, x: bytes, y: bytes) -> bytes:
    """seen_bytes(Seen(id, x, y)) from seen_head(id) and the encoded x and y."""
    return head + b'"x":' + x + b',"y":' + y + b"}"
