"""A run's routers, as the supervisor runs them: the main router, and for hundreds of agents
on one host the mesh of relay routers on loopback, each dialling the main router (fleet router
--relay K --upstream EP), the agents spread over them. One zenoh router takes ~350 client
sessions on a 2-core machine (python -m bench.sessions). Any of them that dies is reported and
restarted on its endpoint (--router-restarts). One part of a run (fleet.run.context).
"""

from __future__ import annotations

import json
from pathlib import Path

import zenoh

from fleet.errors import StartupError
from fleet.run.children import Child, LineReader, python_argv, spawn, wait_logged_line
from fleet.run.context import RunContext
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
    def __init__(self, ctx: RunContext):
        self.ctx = ctx
        opts = ctx.opts
        self.listen = [ctx.scheme(ep) for ep in (opts.listen or ["tcp/127.0.0.1:0"])]
        self.advertise = ctx.scheme(opts.advertise) if opts.advertise else None
        self.n_relays = relays_for(len(ctx.local_agents), opts.relays)
        self.router: Child | None = None
        self.endpoint: str | None = None  # where this host's processes dial the main router
        self.relays: list[Child | None] = []  # the mesh's relay routers, and the endpoints they listen on
        self.relay_endpoints: list[str] = []
        self.restarts = 0
        self._upstream: str | None = None

    def spawn_router(self, name: str, what: str, resolved: Path, listen: list[str], *extra: str
                     ) -> tuple[Child, list[str]]:
        """Start a `fleet router` process (the main one, or a relay with its extra flags) and
        wait for its READY line: (child, locators). "router..." names are stopped last."""
        ctx = self.ctx
        args = ["router", str(resolved), "--run", ctx.run, "--secrets", str(ctx.secrets)]
        if ctx.opts.tls:
            args.append("--tls")
        args += [f"--listen={ep}" for ep in listen] + list(extra) + ctx.zenoh_flags()
        if ctx.forks is not None:  # a fork of a warm process: its imports (~0.6 s of CPU) paid once a run
            child = ctx.forks.spawn(name, "fleet", args, ctx.folder / "logs", timeout_s=ctx.startup_s)
        else:
            child = spawn(name, python_argv("fleet", *args), ctx.folder / "logs", stdout_pipe=True)
        ctx.children.append(child)
        # a forked child's stdout is its log; a spawned one's is a pipe to us
        line = (wait_logged_line(child, "READY ", ctx.startup_s) if ctx.forks is not None
                else LineReader(child).wait_for("READY ", ctx.startup_s))
        if line is None:
            raise StartupError(f"the {what} did not start (see {child.log}): {child.tail(3)}")
        locators = json.loads(line[len("READY "):])
        if not locators:
            raise StartupError(f"the {what} reported no locators")
        return child, locators

    def start_router(self, resolved: Path, listen: list[str]) -> list[str]:
        """Start the main router; its locators."""
        name = "router" if self.router is None else f"router-{self.restarts}"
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
        ctx = self.ctx
        code = child.proc.returncode
        ctx.faults.append(f"{label} died (exit code {code})")
        if ctx.out.isatty():
            print(file=ctx.out)
        ctx.say(f"{label} died (exit code {code})"
                + ("; restarting it" if self.restarts < ctx.opts.router_restarts else ""))
        if self.restarts >= ctx.opts.router_restarts:
            return False
        self.restarts += 1
        try:
            restart()
        except StartupError as exc:
            ctx.faults.append(f"{label.removeprefix('the ')} restart {self.restarts} failed: {exc}")
            return False
        ctx.event(session, "fault", f"{label.removeprefix('the ')} died (exit code {code}); restarted on {endpoint}")
        return True

    def connectable(self, locators: list[str]) -> str:
        """The endpoint this host's processes dial: a locator the router's certificate names
        (with TLS, loopback is always named), else the first one."""
        if self.ctx.opts.tls:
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
            self.relay_endpoints.append(self.connectable(self.start_relay(resolved, k, self.ctx.scheme("tcp/127.0.0.1:0"))))
        if self.n_relays:
            self.ctx.say(f"{self.n_relays} relay routers for the agents on {self.relay_endpoints}")

    def start_relay(self, resolved: Path, k: int, listen: str) -> list[str]:
        """Start (or restart) relay k listening on listen; its locators."""
        name = f"router-relay-{k}" + (f"-{self.restarts}" if self.relays[k] is not None else "")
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
