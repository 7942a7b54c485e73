"""Every decoder turns any payload into a model or a MessageError, never another exception
(issue: one message killed the tracker with RecursionError)."""

from __future__ import annotations

import json

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fleet.errors import MessageError
from fleet.view.viewer import _pose
from fleet.wire.messages import MAX_DEPTH, MODELS, AgentConfig, Event, decode, json_depth, loads_bounded

ALL = [*MODELS.values(), Event, AgentConfig]
json_values = st.recursive(st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=8),
                           lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner,
                                                                                      max_size=4),
                           max_leaves=30)


def outcome(model, payload: bytes):
    try:
        return decode(model, payload, 100_000)
    except MessageError:
        return None


@pytest.mark.parametrize("model", ALL, ids=lambda m: m.__name__)
@pytest.mark.parametrize("payload", [b"[" * 1500, b"{\"a\":" * 3000, b"[" * 8000 + b"]" * 8000,
                                     b'{"seen":' + b"[" * 5000 + b"]" * 5000 + b"}", b"\xff" * 100, b""])
def test_deep_or_junk_payloads_are_a_message_error(model, payload):
    with pytest.raises(MessageError):
        decode(model, payload, 100_000)


@settings(max_examples=300, deadline=None)
@given(data=st.binary(max_size=400))
def test_any_bytes_decode_or_raise_message_error(data):
    for model in ALL:
        outcome(model, data)  # anything but MessageError fails the test


@settings(max_examples=300, deadline=None)
@given(value=json_values, depth=st.integers(0, 3000))
def test_any_json_nested_to_any_depth_decodes_or_raises_message_error(value, depth):
    doc = "[" * depth + json.dumps(value) + "]" * depth
    for model in ALL:
        outcome(model, doc.encode())
    with pytest.raises(MessageError) if depth + json_depth(json.dumps(value).encode()) > MAX_DEPTH else _nothing():
        loads_bounded(doc.encode(), "doc")


@settings(max_examples=200, deadline=None)
@given(data=st.binary(max_size=300) | json_values.map(lambda v: json.dumps(v).encode()))
def test_the_viewers_pose_scan_never_raises(data):
    p = _pose(data)
    assert p is None or len(p) == 3


def test_depth_ignores_brackets_inside_strings():
    assert json_depth(b'{"a": "[[[[{{{{", "b": [[1]]}') == 3
    assert json_depth(b'{"a": "\\"[[[[", "b": 1}') == 1


class _nothing:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False
