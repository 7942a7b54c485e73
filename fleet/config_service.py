"""The supervisor's config service: a queryable answering each agent's resolved config and
the tracker's experiment (fleet/<run>/config/**). Replies are small; the callback is short."""

from __future__ import annotations

import threading

import zenoh

from fleet import keys
from fleet.config import Experiment, resolve
from fleet.messages import agent_config_for


_NEVER = threading.Event()


class ConfigService:
    def __init__(self, session: zenoh.Session, exp: Experiment, run: str):
        exp = resolve(exp)
        self.payloads: dict[str, bytes] = {
            keys.agent_config(run, rid): agent_config_for(exp, run, rid).model_dump_json().encode()
            for rid in exp.robots.id_list()
        }
        self.payloads[keys.tracker_config(run)] = exp.model_dump_json().encode()
        self.served: dict[str, int] = {k: 0 for k in self.payloads}
        self._q = session.declare_queryable(keys.all_configs(run), self._on_query, complete=True)

    def _on_query(self, query: zenoh.Query) -> None:
        key = str(query.key_expr)
        data = self.payloads.get(key)
        if data is not None:
            query.reply(key, data)
            self.served[key] += 1

    def close(self) -> None:
        self._q.undeclare()


def fetch(session: zenoh.Session, key: str, timeout_s: float, stop=None) -> bytes | None:
    """Get one reply for key, retrying until a deadline (the service may come up later)."""
    import time

    end = time.monotonic() + timeout_s
    wait = 0.05
    while time.monotonic() < end and not (stop is not None and stop.is_set()):
        for reply in session.get(key, timeout=min(2.0, max(0.1, end - time.monotonic()))):
            if reply.ok is not None:
                return reply.ok.payload.to_bytes()
        # no replier yet: back off (bounded by the deadline), then ask again
        (stop or _NEVER).wait(wait)
        wait = min(wait * 2, 1.0)
    return None

