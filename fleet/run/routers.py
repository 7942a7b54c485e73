"""A run's routers, as the supervisor runs them: the main router, and for hundreds of agents
on one host the mesh of relay routers on loopback, each dialling the main router (fleet router
--relay K --upstream EP), the agents spread over them. One zenoh router takes ~350 client
sessions on a 2-core machine (python -m bench.sessions). Any of them that dies is reported and
restarted on its endpoint (--router-restarts). A mixin of fleet.run.supervisor.Supervisor,
whose state (run, folder, secrets, opts, children, router, endpoint, relays, relay_endpoints,
n_relays, router_restarts, faults, advertise) it uses.
"""

from __future__ import annotations

import json
from pathlib import Path

import zenoh

from fleet.errors import StartupError
from fleet.run.children import Child, LineReader, python_argv, spawn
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


class Routers:
    def spawn_router(self, name: str, what: str, resolved: Path, listen: list[str], *extra: str
                     ) -> tuple[Child, list[str]]:
        """Start a `fleet router` process (the main one, or a relay with its extra flags) and
        wait for its READY line: (child, locators). "router..." names are stopped last."""
        args = ["router", str(resolved), "--run", self.run, "--secrets", str(self.secrets)]
        if self.opts.tls:
            args.append("--tls")
        args += [f"--listen={ep}" for ep in listen] + list(extra) + self._zenoh_flags()
        child = spawn(name, python_argv("fleet", *args), self.folder / "logs", stdout_pipe=True)
        self.children.append(child)
        line = LineReader(child).wait_for("READY ", self.startup_s)
        if line is None:
            raise StartupError(f"the {what} did not start (see {child.log}): {child.tail(3)}")
        locators = json.loads(line[len("READY "):])
        if not locators:
            raise StartupError(f"the {what} reported no locators")
        return child, locators

    def start_router(self, resolved: Path, listen: list[str]) -> list[str]:
        """Start the main router; its locators."""
        name = "router" if self.router is None else f"router-{self.router_restarts}"
        self.router, locators = self.spawn_router(name, "router", resolved, listen)
        return locators

    def restart_router(self, resolved: Path) -> None:
        """The router died: start it again on the endpoint the clients know."""
        if self.endpoint.startswith("unixsock-stream/"):
            Path(self.endpoint.split("/", 1)[1]).unlink(missing_ok=True)  # the dead router's socket
        self.start_router(resolved, [self.endpoint])

    def revive(self, session: zenoh.Session, child: Child, label: str, endpoint: str, restart) -> bool:
        """A router (main or relay, called label) has died: report it and restart it on its
        endpoint with restart(), within --router-restarts. False if it stays down."""
        code = child.proc.returncode
        self.faults.append(f"{label} died (exit code {code})")
        if self.out.isatty():
            print(file=self.out)
        self.say(f"{label} died (exit code {code})"
                 + ("; restarting it" if self.router_restarts < self.opts.router_restarts else ""))
        if self.router_restarts >= self.opts.router_restarts:
            return False
        self.router_restarts += 1
        try:
            restart()
        except StartupError as exc:
            self.faults.append(f"{label.removeprefix('the ')} restart {self.router_restarts} failed: {exc}")
            return False
        self.event(session, "fault", f"{label.removeprefix('the ')} died (exit code {code}); restarted on {endpoint}")
        return True

    def _connectable(self, locators: list[str]) -> str:
        """The endpoint this host's processes dial: a locator the router's certificate names
        (with TLS, loopback is always named), else the first one."""
        if self.opts.tls:
            for loc in locators:
                if endpoint_host(loc) in ("127.0.0.1", "localhost"):
                    return loc
            if self.advertise:
                return self.advertise
        return locators[0]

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
