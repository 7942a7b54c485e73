"""The supervisor's config service: a queryable answering each agent's resolved config and
the tracker's experiment (fleet/<run>/config/**). Replies are small; the callback is short."""

from __future__ import annotations

import zenoh

from fleet.wire import keys
from fleet.config import Experiment, resolve
from fleet.wire.messages import agent_config_for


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
