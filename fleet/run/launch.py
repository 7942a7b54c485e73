"""Starting a run's processes and waiting for them: the tracker and one agent per robot on
this host (agents forked from the fork server, at most FORK_WINDOW coming up at once, each
dialling the main router or its relay), the commands for the others' hosts, and the liveliness
tokens that say each is up. One part of a run (fleet.run.context).
"""

from __future__ import annotations

import json
import time

from fleet.errors import StartupError
from fleet.run.children import ForkServer, python_argv, spawn
from fleet.run.context import RunContext
from fleet.run.routers import Routers
from fleet.wire import acl, keys, transport

FORK_WINDOW = 24  # forked agents coming up at once (start_processes)


class Launcher:
    def __init__(self, ctx: RunContext, routers: Routers):
        self.ctx = ctx
        self.routers = routers

    def start_forks(self) -> None:
        """The fork server, when agents run on this host (its imports overlap the router's start)."""
        ctx = self.ctx
        if ctx.opts.fork_agents and ctx.local_agents:
            ctx.forks = ForkServer(ctx.folder / "logs", law=ctx.exp.law)

    def close(self) -> None:
        if self.ctx.forks is not None:
            self.ctx.forks.close()

    def commands_for_hosts(self, endpoint: str) -> list[str]:
        ctx = self.ctx
        cmds = []
        if "tracker" in ctx.external:
            cmds.append(f"fleet tracker --run {ctx.run} --credentials {ctx.cred(acl.TRACKER)} "
                        f"--connect {endpoint}")
        for rid in ctx.ids:
            if rid in ctx.external:
                cmds.append(f"fleet agent --run {ctx.run} --id {rid} --credentials "
                            f"{ctx.cred(acl.robot_user(rid))} --connect {endpoint}")
        return cmds

    def start_processes(self, endpoint: str, agents: transport.TokenWatch | None = None,
                        recorder_pid: int | None = None) -> None:
        ctx = self.ctx
        logs = ctx.folder / "logs"
        forked: list[str] = []
        for index, rid in enumerate(ctx.ids):
            if ctx.stop.is_set():  # Ctrl-C while starting: start no more
                break
            if rid not in ctx.external:
                cred = ctx.cred(acl.robot_user(rid))
                args = [f"--run={ctx.run}", f"--id={rid}", f"--credentials={cred}",
                        f"--connect={self.routers.agent_endpoint(index)}",
                        f"--config-timeout={ctx.startup_s:g}", *ctx.zenoh_flags()]
                if ctx.forks is not None:
                    if agents is not None and len(forked) >= FORK_WINDOW:
                        self._pace(agents, forked[-FORK_WINDOW])
                    ctx.children.append(ctx.forks.spawn(f"agent-{rid}", "agents", args, logs))
                    forked.append(rid)
                else:
                    ctx.children.append(spawn(f"agent-{rid}", python_argv("agents", *args), logs))
        if "tracker" not in ctx.external and not ctx.stop.is_set():
            args = [f"--run={ctx.run}", f"--credentials={ctx.cred(acl.TRACKER)}", f"--connect={endpoint}",
                    f"--wait-agents={ctx.startup_s:g}", *ctx.zenoh_flags()]
            # forked like the agents (in a process session of its own all the same): its imports
            # (~0.6 s of CPU) were the last step before a run could start
            ctx.children.append(ctx.forks.spawn("tracker", "tracker_sim", args, logs) if ctx.forks is not None
                                else spawn("tracker", python_argv("tracker_sim", *args), logs))
        pids = {c.name: c.pid for c in ctx.children}
        if recorder_pid is not None:
            pids["recorder"] = recorder_pid
        (ctx.folder / "pids.json").write_text(json.dumps(pids))

    def _pace(self, agents: transport.TokenWatch, rid: str) -> None:
        """Forked agents start in milliseconds: hundreds at once would all knock on the router
        within its connect timeout. Keep at most FORK_WINDOW coming up: wait until the agent
        FORK_WINDOW places back is alive (or dead, or the start-up deadline is near)."""
        ctx = self.ctx
        end = time.monotonic() + ctx.startup_s / 2
        c = ctx.child(f"agent-{rid}")
        while time.monotonic() < end and not ctx.stop.is_set() and (c is None or c.alive()):
            if not agents.wait_for({keys.alive(ctx.run, rid)}, 0.5):
                return

    def wait_tokens(self, agents: transport.TokenWatch, tracker: transport.TokenWatch) -> None:
        ctx = self.ctx
        wanted = {keys.alive(ctx.run, rid): rid for rid in ctx.ids}
        end = time.monotonic() + ctx.startup_s
        while True:
            missing = agents.wait_for(wanted, min(0.5, max(0.0, end - time.monotonic())))
            dead = [c for c in ctx.children if c.name.startswith("agent-") and not c.alive()]
            if dead:
                c = dead[0]
                raise StartupError(f"agent {c.name[6:]} exited with code {c.proc.returncode} before coming up "
                                   f"(see {c.log}): {c.tail(2)}")
            if ctx.stop.is_set():  # Ctrl-C while the processes start: act on it now
                return
            if not missing:
                break
            if time.monotonic() >= end:
                names = sorted(wanted[k] for k in missing)
                raise StartupError(f"robots {names} did not come up within {ctx.startup_s:g} s "
                                   f"(no liveliness token on {keys.all_robots(ctx.run, 'alive')})")
        if ctx.stop.is_set():
            return
        end = time.monotonic() + max(0.1, end - time.monotonic())
        c = ctx.child("tracker")
        # in slices: a tracker that exits while starting (its world could not start) is said at once
        while tracker.wait_for({keys.tracker_alive(ctx.run)}, min(0.5, max(0.0, end - time.monotonic()))):
            if ctx.stop.is_set():
                return
            if c is not None and not c.alive():
                raise StartupError(f"the tracker exited with code {c.proc.returncode} before coming up "
                                   f"(see {c.log}): {c.tail(1)}")
            if time.monotonic() >= end:
                raise StartupError("the tracker did not come up" + (f" (see {c.log}): {c.tail(2)}" if c else ""))
