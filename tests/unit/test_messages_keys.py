import json

import pytest

from fleet.wire import keys
from fleet.errors import BadKeyError, MessageError
from fleet.wire.messages import Cmd, Event, Pose, Position, Truth, decode, encode, model_for_topic, schema_for


def test_keys_spelled_as_design():
    assert keys.pose("run1", "r1") == "fleet/run1/robot/r1/pose"
    assert keys.position("run1", "r1") == "fleet/run1/robot/r1/position"
    assert keys.agent_config("run1", "r1") == "fleet/run1/config/robot/r1"
    assert keys.clock("run1") == "fleet/run1/clock"
    assert keys.everything("run1") == "fleet/run1/**"


def test_per_tick_keys_are_the_runs_frequent_keys_by_transport():
    views = keys.per_tick("x", ["r1", "r2"], views=True)
    assert keys.view("x", "r2") in views and keys.pose("x", "r2") not in views
    on_keys = keys.per_tick("x", ["r1", "r2"], views=False)
    assert {keys.pose("x", "r1"), keys.position("x", "r1")} <= set(on_keys) and keys.view("x", "r1") not in on_keys
    for got, per_robot in ((views, 4), (on_keys, 5)):
        assert len(got) == len(set(got)) == 2 * per_robot + 3
        assert {keys.clock("x"), keys.tracker_events("x"), keys.supervisor_events("x")} <= set(got)
        assert all(keys.parse(k).run == "x" for k in got)


@pytest.mark.parametrize("bad", ["a/b", "r 1", "", "*", "**", "r1\n", "-x", "r1$", "é"])
def test_invalid_ids_refused(bad):
    with pytest.raises(BadKeyError):
        keys.pose("run", bad)


def test_parse_round_trip():
    p = keys.parse(keys.cmd("x", "r-2"))
    assert (p.run, p.kind, p.robot, p.topic) == ("x", "robot", "r-2", "cmd")
    for key, kind in ((keys.robot_events("x", "r1"), "robot"), (keys.tracker_events("x"), "tracker"),
                      (keys.supervisor_events("x"), "supervisor")):
        p = keys.parse(key)
        assert p.kind == kind and p.is_events and model_for_topic(key) is Event
    assert keys.parse(keys.robot_events("x", "r1")).robot == "r1"
    with pytest.raises(BadKeyError):
        keys.parse("fleet/x/events")  # the shared events key is gone: one key per source
    with pytest.raises(BadKeyError):
        keys.parse("fleet/x/robot/r1/heading")


def test_round_trip_and_schema():
    m = Cmd(t=1.0, seq=3, v=0.2, omega=-0.1)
    assert decode(Cmd, encode(m)) == m
    assert model_for_topic(keys.truth("x", "a")) is Truth
    schema = json.loads(schema_for(Pose))
    assert schema["additionalProperties"] is False


@pytest.mark.parametrize("payload,match", [
    (b"not json", "bad Cmd"),
    (b'{"t": 0, "seq": 0, "v": 0.1, "omega": 0.1, "heading": 1}', "heading"),
    (b'{"t": 0, "seq": 0, "v": NaN, "omega": 0.1}', "NaN"),
    (b'{"t": 0, "seq": 0, "v": 0.1, "omega": Infinity}', "Infinity"),
    (b'{"t": 0, "seq": 0, "v": 1e999, "omega": 0.1}', "v"),  # parses as inf
    # strict types: nothing is coerced
    (b'{"t": 0, "seq": 0, "v": "0.1", "omega": 0.1}', "v"),
    (b'{"t": 0, "seq": 0, "v": true, "omega": 0.1}', "v"),
    (b'{"t": 0, "seq": 0, "v": 0.1, "omega": 0.1, "safe": "yes"}', "safe"),
    (b'{"t": 0, "seq": 0, "v": 0.1, "omega": 0.1, "safe": 1}', "safe"),
    (b'{"t": 0, "seq": 1.0, "v": 0.1, "omega": 0.1}', "seq"),
    (b'{"t": 0, "seq": 0, "v": 0.1, "v": 0.2, "omega": 0.1}', "duplicate key 'v'"),
    (b'{"t": 0, "seq": 0, "v": 0.1, "omega": 0.1}' + b" " * 1_000_000, "bytes, more than"),
    (b"[1, 2, 3]", "expected a JSON object"),
    (b"\xff\xfe\x00junk", "not JSON"),
    (b'{"t": 0, "seq": -1, "v": 0.1, "omega": 0.1}', "seq"),
    (b'{"ver": 2, "t": 0, "seq": 0, "v": 0.1, "omega": 0.1}', "ver"),
])
def test_malformed_payloads_raise_message_error(payload, match):
    with pytest.raises(MessageError, match=match):
        decode(Cmd, payload)


def test_position_carries_no_heading():
    assert "theta" not in Position.model_fields


def test_integers_are_numbers_and_events_have_known_kinds_only():
    assert decode(Cmd, b'{"t": 0, "seq": 0, "v": 0, "omega": 1}').v == 0.0  # JSON has one number type
    assert decode(Event, b'{"source": "x", "kind": "finished"}').kind == "finished"
    with pytest.raises(MessageError, match="kind"):
        decode(Event, b'{"source": "x", "kind": "exploded"}')
    with pytest.raises(MessageError, match="counts"):
        decode(Event, b'{"source": "x", "kind": "counts", "counts": {"ticks": "many"}}')


def test_view_round_trips_and_is_bounded_by_its_neighbours():
    from fleet.wire.messages import Seen, View, view_bytes

    v = View(seq=3, t=0.15, x=1.0, y=2.0, theta=0.5, seen=[Seen(id=f"r{k}", x=0.1 * k, y=-0.2) for k in range(49)])
    data = encode(v)
    assert decode(View, data, view_bytes(49)) == v and b'"theta"' in data and data.count(b'"theta"') == 1
    assert len(data) < view_bytes(49) and keys.parse(keys.view("run", "r1")).topic == "view"
    with pytest.raises(MessageError, match="bytes"):
        decode(View, data, view_bytes(2))  # a view of two neighbours is never this large
    with pytest.raises(MessageError):
        decode(View, data.replace(b'"id":"r7"', b'"id":"-r7"'), view_bytes(49))


def _outcome(fn, model, payload, limit=None):
    try:
        return fn(model, payload, limit) if limit else fn(model, payload)
    except MessageError:
        return "refused"


def test_the_fast_decode_accepts_and_refuses_exactly_what_the_reference_does():
    """decode() parses with pydantic's JSON parser and counts keys to catch repeats; every case
    here, compact or spaced, nested or not, must come out as json.loads + validate has it."""
    from fleet.wire.messages import Seen, View, _decode_reference, view_bytes

    view = encode(View(seq=3, t=0.15, x=1.0, y=2.0, theta=0.5, seen=[Seen(id=f"r{k}", x=0.1 * k, y=-0.2) for k in range(5)]))
    event = encode(Event(source="agent/r1", kind="warning", detail='a "quoted": detail', counts={"a": 1, "b": 2}))
    cases = [
        (View, view), (Event, event), (Cmd, encode(Cmd(t=1.0, seq=3, v=0.2, omega=-0.1))),
        (View, view.replace(b'{"id":"r2","x":0.2,', b'{"id":"r2","x":0.2,"x":0.3,')),  # repeated inside a neighbour
        (View, view.replace(b'"theta":0.5', b'"theta" :0.5, "x" :9')),  # repeated, spaced
        (View, view.replace(b'"theta":0.5', b'"theta" : 0.5')),  # spaced, valid
        (Event, event.replace(b'"counts":{"a":1', b'"counts":{"a":1,"a":3')),  # repeated in a dict
        (Event, event.replace(b'"source":"agent/r1"', b'"source":"agent/r1","source":"x"')),
        (Cmd, b'{"t": 0, "seq": 0, "v": 0.1, "omega": 0.1}'), (Cmd, b'\xef\xbb\xbf{"t": 0, "seq": 0, "v": 0.1, "omega": 0.1}'),
        (Cmd, b'{"t": 0, "seq": 0, "v": 0.1, "omega": 0.1} x'), (Cmd, b'{"t": 0, "seq": 0, "v": 0.1, "omega": NaN}'),
    ]
    refused = 0
    for model, payload in cases:
        limit = view_bytes(5) if model is View else None
        fast, ref = _outcome(decode, model, payload, limit), _outcome(_decode_reference, model, payload)
        assert fast == ref, (model.__name__, payload)
        refused += fast == "refused"
    assert refused == 6
    assert decode(Event, event).detail == 'a "quoted": detail'
