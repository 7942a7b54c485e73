"""One robot's agent process: its Zenoh session, its config from the supervisor, its node
(agents.node) until the run ends, then its counts on stdout (``fleet agent``, ``python -m agents``)."""

from __future__ import annotations

import json

import zenoh

from agents.node import AgentNode
from fleet.errors import StartupError
from fleet.wire import keys
from fleet.wire.lifecycle import stop_event
from fleet.wire.messages import AgentConfig
from fleet.wire.transport import fetch, flush, open_client


def fetch_config(session: zenoh.Session, run: str, rid: str, timeout_s: float, stop) -> AgentConfig:
    data = fetch(session, keys.agent_config(run, rid), timeout_s, stop)
    if data is None:
        raise StartupError(f"agent {rid}: no config on {keys.agent_config(run, rid)} within {timeout_s:g} s "
                           f"(is the supervisor up, and are the credentials those of robot-{rid}?)")
    try:
        cfg = AgentConfig.model_validate_json(data)
    except ValueError as exc:
        raise StartupError(f"agent {rid}: bad config reply: {exc}") from None
    if cfg.id != rid or cfg.run != run:
        raise StartupError(f"agent {rid}: config is for {cfg.run}/{cfg.id}")
    return cfg


def main(args) -> int:
    keys.check_id(args.run, "run id")
    keys.check_id(args.id)
    stop = stop_event()
    session = open_client(args, args.credentials)
    try:
        cfg = fetch_config(session, args.run, args.id, getattr(args, "config_timeout", 20.0), stop)
        node = AgentNode(session, cfg, stop)
        try:
            node.run()
        finally:
            node.close()
            flush(session, keys.agent_config(args.run, args.id))  # the last events reach the recording
        print(json.dumps(node.all_counts()), flush=True)
    finally:
        session.close()
    return 0
