"""The router mesh of a run with hundreds of agents on one host: relay routers on loopback,
each dialling the main router (fleet router --relay K --upstream EP), the agents spread over
them, and a dead relay restarted on its endpoint. One zenoh router takes ~350 client sessions
on a 2-core machine (python -m bench.sessions). A mixin of fleet.run.supervisor.Supervisor,
whose state (endpoint, relays, relay_endpoints, n_relays, router_restarts) and spawn_router
and revive (the main router's restart, shared) it uses.
"""

from __future__ import annotations

from pathlib import Path

import zenoh

from fleet.errors import StartupError
from fleet.run.router import endpoint_host

ROUTER_AGENTS = 250  # beyond this many local agents, they go to relays
ROBOTS_PER_RELAY = 200


def relays_for(local_agents: int, asked: int | None) -> int:
    """How many relays: as asked (--relays), else none up to ROUTER_AGENTS, then one per 200."""
    if asked is not None:
        if asked < 0:
            raise StartupError(f"--relays {asked}: give 0 or more")
        return asked
    return 0 if local_agents <= ROUTER_AGENTS else -(-local_agents // ROBOTS_PER_RELAY)


class Mesh:
    def start_relays(self, resolved: Path, locators: list[str]) -> None:
        """The mesh: relays on loopback for this host's agents, each dialling the main router."""
        loop = [loc for loc in locators if endpoint_host(loc) in ("127.0.0.1", "localhost")]
        self._upstream = loop[0] if loop else self.endpoint
        for k in range(self.n_relays):
            self.relays.append(None)
            self.relay_endpoints.append(self._connectable(self.start_relay(resolved, k, self._scheme("tcp/127.0.0.1:0"))))
        if self.n_relays:
            self.say(f"{self.n_relays} relay routers for the agents on {self.relay_endpoints}")

    def start_relay(self, resolved: Path, k: int, listen: str) -> list[str]:
        """Start (or restart) relay k listening on listen; its locators."""
        name = f"router-relay-{k}" + (f"-{self.router_restarts}" if self.relays[k] is not None else "")
        self.relays[k], locators = self.spawn_router(name, f"relay {k}", resolved, [listen], f"--relay={k}",
                                                     f"--upstream={self._upstream}")
        return locators

    def agent_endpoint(self, index: int) -> str:
        """Where the index-th robot's agent dials: the main router, or its relay in the mesh."""
        return self.relay_endpoints[index % len(self.relay_endpoints)] if self.relay_endpoints else self.endpoint

    def relays_up(self, session: zenoh.Session, resolved: Path) -> bool:
        """Restart any relay that died (within --router-restarts); False if one is down for good."""
        for k, relay in enumerate(self.relays):
            ep = self.relay_endpoints[k]
            if not relay.alive() and not self.revive(session, relay, f"relay {k}", ep,
                                                     lambda k=k, ep=ep: self.start_relay(resolved, k, ep)):
                return False
        return True
