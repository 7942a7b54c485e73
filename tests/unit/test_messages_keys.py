import json

import pytest

from fleet.wire import keys
from fleet.errors import KeyError_, MessageError
from fleet.wire.messages import Cmd, Pose, Position, Truth, decode, encode, model_for_topic, schema_for


def test_keys_spelled_as_design():
    assert keys.pose("run1", "r1") == "fleet/run1/robot/r1/pose"
    assert keys.position("run1", "r1") == "fleet/run1/robot/r1/position"
    assert keys.agent_config("run1", "r1") == "fleet/run1/config/robot/r1"
    assert keys.clock("run1") == "fleet/run1/clock"
    assert keys.everything("run1") == "fleet/run1/**"


@pytest.mark.parametrize("bad", ["a/b", "r 1", "", "*", "**"])
def test_invalid_ids_refused(bad):
    with pytest.raises(KeyError_):
        keys.pose("run", bad)


def test_parse_round_trip():
    p = keys.parse(keys.cmd("x", "r-2"))
    assert (p.run, p.kind, p.robot, p.topic) == ("x", "robot", "r-2", "cmd")
    assert keys.parse(keys.events("x")).kind == "events"
    with pytest.raises(KeyError_):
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
    (b'{"t": 0, "seq": 0, "v": NaN, "omega": 0.1}', "v"),
    (b'{"t": 0, "seq": 0, "v": 0.1, "omega": Infinity}', "omega"),
    (b'{"t": 0, "seq": -1, "v": 0.1, "omega": 0.1}', "seq"),
    (b'{"ver": 2, "t": 0, "seq": 0, "v": 0.1, "omega": 0.1}', "ver"),
])
def test_malformed_payloads_raise_message_error(payload, match):
    with pytest.raises(MessageError, match=match):
        decode(Cmd, payload)


def test_position_carries_no_heading():
    assert "theta" not in Position.model_fields
