"""Starting a run's processes and waiting for them: the tracker and one agent per robot on
this host (agents forked from the fork server, at most FORK_WINDOW coming up at once), the
commands for the others' hosts, and the liveliness tokens that say each is up. A mixin of
fleet.run.supervisor.Supervisor, whose state (ids, run, external, children, forks, cred,
startup_s, stop, opts, folder) it uses.
"""

from __future__ import annotations

import json
import time

from fleet.errors import StartupError
from fleet.run.children import Child, python_argv, spawn
from fleet.wire import acl, keys, transport

FORK_WINDOW = 24  # forked agents coming up at once (start_processes)


class Launcher:
    def _zenoh_flags(self) -> list[str]:
        return [f"--zenoh-config={self.opts.zenoh_config}"] if self.opts.zenoh_config else []

    def commands_for_hosts(self, endpoint: str) -> list[str]:
        cmds = []
        if "tracker" in self.external:
            cmds.append(f"fleet tracker --run {self.run} --credentials {self.cred(acl.TRACKER)} "
                        f"--connect {endpoint}")
        for rid in self.ids:
            if rid in self.external:
                cmds.append(f"fleet agent --run {self.run} --id {rid} --credentials "
                            f"{self.cred(acl.robot_user(rid))} --connect {endpoint}")
        return cmds

    def start_processes(self, endpoint: str, agents: transport.TokenWatch | None = None) -> None:
        logs = self.folder / "logs"
        forked: list[str] = []
        for index, rid in enumerate(self.ids):
            if self.stop.is_set():  # Ctrl-C while starting: start no more
                break
            if rid not in self.external:
                cred = self.cred(acl.robot_user(rid))
                args = [f"--run={self.run}", f"--id={rid}", f"--credentials={cred}",
                        f"--connect={self.agent_endpoint(index)}",
                        f"--config-timeout={self.startup_s:g}", *self._zenoh_flags()]
                if self.forks is not None:
                    if agents is not None and len(forked) >= FORK_WINDOW:
                        self._pace(agents, forked[-FORK_WINDOW])
                    self.children.append(self.forks.spawn(f"agent-{rid}", "agents", args, logs))
                    forked.append(rid)
                else:
                    self.children.append(spawn(f"agent-{rid}", python_argv("agents", *args), logs))
        if "tracker" not in self.external and not self.stop.is_set():
            self.children.append(spawn("tracker", python_argv(
                "tracker_sim", f"--run={self.run}", f"--credentials={self.cred(acl.TRACKER)}",
                f"--connect={endpoint}", f"--wait-agents={self.startup_s:g}", *self._zenoh_flags()), logs))
        pids = {c.name: c.pid for c in self.children}
        if self.recorder is not None:
            pids["recorder"] = self.recorder.child.pid
        (self.folder / "pids.json").write_text(json.dumps(pids))

    def _pace(self, agents: transport.TokenWatch, rid: str) -> None:
        """Forked agents start in milliseconds: hundreds at once would all knock on the router
        within its connect timeout. Keep at most FORK_WINDOW coming up: wait until the agent
        FORK_WINDOW places back is alive (or dead, or the start-up deadline is near)."""
        end = time.monotonic() + self.startup_s / 2
        c = self.child(f"agent-{rid}")
        while time.monotonic() < end and not self.stop.is_set() and (c is None or c.alive()):
            if not agents.wait_for({keys.alive(self.run, rid)}, 0.5):
                return

    def child(self, name: str) -> Child | None:
        return next((c for c in self.children if c.name == name), None)

    def wait_tokens(self, agents: transport.TokenWatch, tracker: transport.TokenWatch) -> None:
        wanted = {keys.alive(self.run, rid): rid for rid in self.ids}
        end = time.monotonic() + self.startup_s
        while True:
            missing = agents.wait_for(wanted, min(0.5, max(0.0, end - time.monotonic())))
            dead = [c for c in self.children if c.name.startswith("agent-") and not c.alive()]
            if dead:
                c = dead[0]
                raise StartupError(f"agent {c.name[6:]} exited with code {c.proc.returncode} before coming up "
                                   f"(see {c.log}): {c.tail(2)}")
            if self.stop.is_set():  # Ctrl-C while the processes start: act on it now
                return
            if not missing:
                break
            if time.monotonic() >= end:
                names = sorted(wanted[k] for k in missing)
                raise StartupError(f"robots {names} did not come up within {self.startup_s:g} s "
                                   f"(no liveliness token on {keys.all_robots(self.run, 'alive')})")
        left = max(0.1, end - time.monotonic())
        if self.stop.is_set():
            return
        end = time.monotonic() + left
        c = self.child("tracker")
        # in slices: a tracker that exits while starting (its world could not start) is said at once
        while tracker.wait_for({keys.tracker_alive(self.run)}, min(0.5, max(0.0, end - time.monotonic()))):
            if c is not None and not c.alive():
                raise StartupError(f"the tracker exited with code {c.proc.returncode} before coming up "
                                   f"(see {c.log}): {c.tail(1)}")
            if time.monotonic() >= end or self.stop.is_set():
                if self.stop.is_set():
                    return
                raise StartupError("the tracker did not come up" + (f" (see {c.log}): {c.tail(2)}" if c else ""))

