"""When an agent on a host of its own leaves: once the tracker it saw is gone for the grace.
Nobody stops it on a LAN deployment, so a tracker it failed to notice would keep it for ever
(CI: a 4 s lockstep run on emulated hosts left one agent waiting after the run)."""

import threading

import pytest

import agents.node
from agents.node import AgentNode
from fleet.config_io import parse_experiment
from fleet.wire import keys
from fleet.wire.messages import agent_config_for
from tests.conftest import experiment
from tests.integration.conftest import Collector

pytestmark = pytest.mark.integration


def _started(session, run: str, rid: str, clock: str) -> tuple[AgentNode, threading.Thread, Collector]:
    cfg = agent_config_for(parse_experiment(experiment(clock={"mode": clock})), run, rid)
    events = Collector()
    session.declare_subscriber(keys.robot_events(run, rid), events)
    node = AgentNode(session, cfg, threading.Event(), log=lambda m: None)
    loop = threading.Thread(target=node.run, daemon=True)
    loop.start()
    # 'started' is said just before the timers' loop, which then sleeps its idle time
    assert events.wait(lambda it: any(b'"started"' in d for _k, d in it), 10)
    return node, loop, events


def test_a_tracker_that_came_and_went_within_one_idle_sleep_still_ends_the_agent(session, monkeypatch):
    monkeypatch.setattr(agents.node, "TRACKER_GRACE_S", 0.5)
    node, loop, events = _started(session, "life", "r1", "lockstep")
    try:
        # a whole short lockstep run, between two looks of the agent's loop
        session.liveliness().declare_token(keys.tracker_alive("life")).undeclare()
        loop.join(timeout=10)
        assert not loop.is_alive(), "the agent missed the tracker and waits for ever"
        assert events.wait(lambda it: any(b'"stopped"' in d for _k, d in it), 5)
    finally:
        node.stop.set()
        loop.join(timeout=5)
        node.close()


def test_an_agent_that_never_saw_a_tracker_keeps_waiting_for_one(session, monkeypatch):
    monkeypatch.setattr(agents.node, "TRACKER_GRACE_S", 0.1)
    node, loop, _events = _started(session, "wait", "r1", "lockstep")
    try:
        # the tracker may start after its agents: no tracker yet is not the end of the run
        loop.join(timeout=1.0)
        assert loop.is_alive()
    finally:
        node.stop.set()
        loop.join(timeout=5)
        node.close()
        assert not loop.is_alive()
