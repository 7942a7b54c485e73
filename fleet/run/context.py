"""What every part of a run shares (fleet.run.supervisor composes the parts: routers, launch,
recording, reporting): the resolved experiment and the options, the run's id, folder and
secrets, the robots run here and elsewhere, the child processes, the stop event, the console,
and the faults and deaths the verdict reports."""

from __future__ import annotations

import sys
from pathlib import Path

import zenoh

from fleet.config import Experiment, resolve
from fleet.errors import StartupError
from fleet.run.children import Child, ForkServer
from fleet.run.folders import check_run_folder, claim_run_folder, run_id
from fleet.wire import keys
from fleet.wire.lifecycle import stop_event
from fleet.wire.messages import Event, encode


def stop_grace_s(exp: Experiment, grace_s: float, robots: int) -> float:
    """How long a stop waits for the children before it kills them: grace_s, or on a live
    world what the tracker's stop may take (every zero waited for, world.ros2.stop_s), its
    last event and flush (tracker_sim.node.STOP_FLUSH_S, 2 s) and a second more: killed
    sooner, its last stops would be lost."""
    if exp.world.kind != "ros2":
        return grace_s
    return max(grace_s, exp.world.ros2.stop_s(robots) + 3.0)


class RunContext:
    def __init__(self, exp: Experiment, config_text: bytes, opts):
        self.exp = resolve(exp)
        self.opts = opts
        # absolute: every path printed says where it is, wherever the user stands
        if opts.out:
            self.run = run_id(self.exp)
            self.folder = Path(opts.out).absolute()
            check_run_folder(self.folder)
        else:
            self.run, self.folder = claim_run_folder(self.exp, Path("runs").absolute())
        self.secrets = self.folder / "secrets"
        self.config_text = config_text
        self.ids = self.exp.robots.id_list()
        self.external = set(self.ids) | {"tracker"} if opts.deploy == "lan" else set(opts.external)
        unknown = self.external - set(self.ids) - {"tracker"}
        if unknown:
            raise StartupError(f"--external names unknown robots {sorted(unknown)}")
        self.local_agents = [rid for rid in self.ids if rid not in self.external]
        # spawning and importing take ~0.1-0.2 s an agent on 2 cores: the deadline grows with n
        self.startup_s = opts.startup_timeout_s or 30.0 + 0.2 * max(0, len(self.ids) - 50)
        self.children: list[Child] = []
        self.forks: ForkServer | None = None  # the run's fork server (Launcher.start_forks): every local child forks from it
        self.grace_s = stop_grace_s(self.exp, opts.grace_s, len(self.ids))  # what a stop gives the children
        self.stop = stop_event()
        self.out = sys.stdout
        self.faults: list[str] = []
        self.died: dict[str, int] = {}  # agents that exited mid-run: name -> exit code
        self.cpu_at_start = None  # host_cpu.snapshot() as the robots start: the report's host line

    def scheme(self, endpoint: str) -> str:
        """tcp/ endpoints become tls/ ones when the run uses mutual TLS."""
        if self.opts.tls and endpoint.startswith("tcp/"):
            return "tls/" + endpoint[4:]
        return endpoint

    def cred(self, user: str) -> Path:
        """Where a user's identity is: a TLS bundle folder, or a usrpwd credentials file."""
        return self.secrets / user if self.opts.tls else self.secrets / f"{user}.cred.json"

    def zenoh_flags(self) -> list[str]:
        return [f"--zenoh-config={self.opts.zenoh_config}"] if self.opts.zenoh_config else []

    def say(self, msg: str) -> None:
        if not self.opts.quiet:
            print(msg, file=self.out, flush=True)

    def child(self, name: str) -> Child | None:
        return next((c for c in self.children if c.name == name), None)

    def event(self, session: zenoh.Session, kind: str, detail: str = "") -> None:
        session.put(keys.supervisor_events(self.run), encode(Event(source="supervisor", kind=kind, detail=detail)))
