"""Callbacks that fail are counted and said, never silent, and the node goes on (the
agent answers in its zenoh callback, the lockstep tracker applies commands in theirs)."""

import threading

import pytest

from agents.node import AgentNode
from fleet.config_io import parse_experiment
from fleet.wire import keys
from fleet.wire.messages import Cmd, Seen, View, agent_config_for, encode
from tests.conftest import experiment
from tracker_sim.node import TrackerNode

pytestmark = pytest.mark.integration


class Sample:
    """What a zenoh callback is handed: a key and a payload (here one that may refuse)."""

    def __init__(self, key: str, data: bytes | None):
        self.key_expr, self._data = key, data
        self.payload = self

    def to_bytes(self) -> bytes:
        if self._data is None:
            raise RuntimeError("this payload will not give its bytes")
        return self._data


def test_an_agent_callback_that_fails_is_counted_and_the_agent_goes_on(session):
    exp = parse_experiment(experiment(tracker={"transport": "view"}))
    cfg = agent_config_for(exp, "cb", "r1")
    said = []
    node = AgentNode(session, cfg, threading.Event(), log=said.append)
    try:
        node.on_sample("view", None, Sample(keys.view("cb", "r1"), None))
        assert node.counts["callback_errors"] == 1 and "callback failed" in said[0]
        others = [Seen(id=j, x=float(k), y=1.0) for k, j in enumerate(cfg.neighbours)]
        view = encode(View(seq=0, t=0.0, x=0.0, y=0.0, theta=0.0, cov=[0.0] * 9, seen=others))
        node.on_sample("view", None, Sample(keys.view("cb", "r1"), view))
        # the tick was complete in one message: answered in the callback itself
        assert node.counts["commands"] == 1 and node.last_answered == 0
    finally:
        node.close()


def test_a_tracker_command_callback_that_fails_is_counted_and_late_answers_are_counted(session):
    exp = parse_experiment(experiment())
    said = []
    node = TrackerNode(session, exp, "cb", threading.Event(), log=said.append)
    try:
        node._on_cmd(Sample(keys.cmd("cb", "r1"), None))
        assert node.counts["callback_errors"] == 1 and "callback failed" in said[0]
        # lockstep: tick 0 open, r1 answers it; an answer to a tick no longer open is late
        with node.lock:
            node.collecting = (0, set(), {"r1", "r2"})
            node.tick_done.clear()
        node._on_cmd(Sample(keys.cmd("cb", "r1"), encode(Cmd(t=0.0, seq=0, v=0.1, omega=0.0))))
        assert node.collecting[1] == {"r1"} and not node.tick_done.is_set()
        node._on_cmd(Sample(keys.cmd("cb", "r2"), encode(Cmd(t=0.0, seq=0, v=0.1, omega=0.0))))
        assert node.tick_done.is_set()  # the last answer closes the tick
        with node.lock:
            node.collecting = None
            node.core.step()
        node._on_cmd(Sample(keys.cmd("cb", "r2"), encode(Cmd(t=0.0, seq=0, v=0.1, omega=0.0))))
        assert node.counts["cmd_late"] == 1
    finally:
        node.close()
