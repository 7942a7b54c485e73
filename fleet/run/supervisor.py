"""fleet run: one experiment over real processes and Zenoh, recorded to MCAP.

Order of things: resolve the config and make a new run folder (one that already holds a run
is refused); generate fresh credentials in a new private folder; start the router (port 0 on
loopback unless told otherwise) and read its locators; open the supervisor session; serve
configs; start the recorder; start the tracker and one agent per robot (or print their
commands for other hosts); wait for every liveliness token; run until the tracker finishes
(or the criterion has held, with stop_on_pass); stop children (SIGINT, then SIGKILL), finish
the recording, remove the secrets, write summary.json.

A run that was not observed did not pass (docs/design.md, Trust): a router that dies is restarted
on the same endpoint (up to --router-restarts times; fleet.run.routers) and reported; a dead
tracker or recorder, or a recording that misses ticks the tracker ran, fails the run and says
which, with counts.
"""

from __future__ import annotations

import json
import shutil
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import foxglove
import zenoh

from fleet.config import Experiment, resolve
from fleet.analysis.tolerances import describe
from fleet.errors import StartupError
from fleet.run import host_cpu
from fleet.run.children import Child, ForkServer, stop_all
from fleet.run.launch import Launcher
from fleet.run.routers import Routers, relays_for
from fleet.run.config_service import ConfigService
from fleet.run.folders import check_run_folder, claim_run_folder, run_id
from fleet.run.progress import Progress
from fleet.run.observer import Observer
from fleet.run.recorder_link import RecorderProcess, Recording
from fleet.run.reporting import Reporting
from fleet.view.live import serve
from fleet.view.viewer import Viewer, spec_for
from fleet.run.router import WILDCARDS, endpoint_host, make_secrets
from fleet.wire import acl, keys, transport
from fleet.wire.lifecycle import stop_event
from fleet.wire.messages import Event, encode

ANSWERS_DRAIN_S = 2.0  # the longest the end of a run waits for the live agents' answers to the last tick
RECORD_STALL_S = 10.0  # the end of a run waits for the ticks on their way to the recorder while it writes; this long idle, no more
TRACKER_GONE_S = 10.0  # an external tracker whose token is gone this long has ended (a router restart is shorter)


@dataclass
class RunOptions:
    out: Path | None = None  # run folder (default runs/<run>)
    listen: list[str] | None = None  # router endpoints (default tcp/127.0.0.1:0)
    advertise: str | None = None  # endpoint printed for other hosts (lan)
    deploy: str = "local"  # local | lan
    external: set[str] = field(default_factory=set)  # robot ids (or 'tracker') started elsewhere
    startup_timeout_s: float | None = None  # None: 30 s, and 0.2 s more a robot beyond 50
    grace_s: float = 5.0
    quiet: bool = False
    zenoh_config: str | None = None  # passed to the router and every child process
    router_restarts: int = 3  # a router that dies is restarted on the same endpoint this often
    tls: bool = False  # mutual TLS (per-run CA, a certificate per process) instead of usrpwd
    live: tuple[str, int] | None = None  # serve the viewer channels to Foxglove on (host, port)
    fork_agents: bool = True  # agents forked from a warm fork server (fleet.run.forkserver), or exec'd
    relays: int | None = None  # relay routers for this host's agents (None: as many as the run needs)


class Supervisor(Launcher, Routers, Recording, Reporting):
    def __init__(self, exp: Experiment, config_text: bytes, opts: RunOptions):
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
        self.children: list[Child] = []
        self.cpu_at_start = None  # host_cpu.snapshot() as the robots start: the report's host line
        self.forks: ForkServer | None = None  # started by execute() when agents run here
        self.router: Child | None = None
        self.recorder: RecorderProcess | None = None
        self.processes: dict = {}
        self.start_ns = 0
        self.endpoint: str | None = None
        self.relays: list[Child] = []  # the mesh's relay routers, and the endpoints they listen on
        self.relay_endpoints: list[str] = []
        self.ids = self.exp.robots.id_list()
        if opts.deploy == "lan":
            self.external = set(self.ids) | {"tracker"}
        else:
            self.external = set(opts.external)
        unknown = self.external - set(self.ids) - {"tracker"}
        if unknown:
            raise StartupError(f"--external names unknown robots {sorted(unknown)}")
        self.listen = [self._scheme(ep) for ep in (opts.listen or ["tcp/127.0.0.1:0"])]
        self.advertise = self._scheme(opts.advertise) if opts.advertise else None
        if opts.tls and self.external and self.advertise is None and any(
                endpoint_host(ep) in WILDCARDS for ep in self.listen):
            raise StartupError("mutual TLS across hosts: give --advertise tls/HOST:PORT, the address the other "
                               "hosts dial (it goes in the router's certificate)")
        # spawning and importing take ~0.1-0.2 s an agent on 2 cores: the deadline grows with n
        self.startup_s = opts.startup_timeout_s or 30.0 + 0.2 * max(0, len(self.ids) - 50)
        self.stop = stop_event()
        self.out = sys.stdout
        self.died: dict[str, int] = {}
        self.disk_full = False
        self.faults: list[str] = []
        self.router_restarts = 0
        self.local_agents = [rid for rid in self.ids if rid not in self.external]
        self.n_relays = relays_for(len(self.local_agents), opts.relays)

    def _scheme(self, endpoint: str) -> str:
        """tcp/ endpoints become tls/ ones when the run uses mutual TLS."""
        if self.opts.tls and endpoint.startswith("tcp/"):
            return "tls/" + endpoint[4:]
        return endpoint

    def cred(self, user: str) -> Path:
        """Where a user's identity is: a TLS bundle folder, or a usrpwd credentials file."""
        return self.secrets / user if self.opts.tls else self.secrets / f"{user}.cred.json"

    def say(self, msg: str) -> None:
        if not self.opts.quiet:
            print(msg, file=self.out, flush=True)

    # -- set up
    def write_run_files(self) -> Path:
        resolved = self.folder / "resolved.json"
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            (self.folder / "experiment.yaml").write_bytes(self.config_text)
            resolved.write_text(self.exp.model_dump_json(indent=2))
        except OSError as exc:  # exit 2, one line: nothing has started yet
            raise StartupError(f"--out {self.folder}: cannot write the run folder: {exc.strerror}") from None
        hosts = [endpoint_host(ep) for ep in self.listen + ([self.advertise] if self.advertise else [])]
        make_secrets(self.exp, self.secrets, self.opts.tls, hosts, self.n_relays)
        return resolved

    def event(self, session: zenoh.Session, kind: str, detail: str = "") -> None:
        session.put(keys.supervisor_events(self.run), encode(Event(source="supervisor", kind=kind, detail=detail)))

    # -- run
    def watch(self, progress: Progress, agents: transport.TokenWatch, session: zenoh.Session,
              recorder: RecorderProcess, resolved: Path, tracker: transport.TokenWatch | None = None) -> str:
        """Wait for the end; return why: finished | passed | interrupted | tracker-died |
        router-died | recorder-died | tracker-gone (an external tracker left without its
        'finished' event reaching us)."""
        tty = self.out.isatty()
        last_print = 0.0
        started = time.monotonic()
        seen_dead: set[str] = set()
        tracker_gone_since: float | None = None
        while True:
            # refresh period of the progress line; the tracker's 'finished' ends the wait at once
            progress.tracker_done.wait(0.25)
            if self.stop.is_set():
                return "interrupted"
            tr = self.child("tracker")
            if progress.tracker_done.is_set():
                return "finished"
            if tr is None and tracker is not None:
                # a tracker on another host: we have only its token. Gone for longer than a
                # router restart lasts, it has ended (or died); the verdict judges the recording
                if keys.tracker_alive(self.run) in tracker.snapshot():
                    tracker_gone_since = None
                elif tracker_gone_since is None:
                    tracker_gone_since = time.monotonic()
                elif time.monotonic() - tracker_gone_since > TRACKER_GONE_S:
                    self.faults.append("the tracker's token went away without its 'finished' event arriving")
                    return "tracker-gone"
            if not recorder.alive():
                self.faults.append(f"the recorder stopped: {recorder.failure}")
                return "recorder-died"
            if self.router is not None and not self.router.alive() and not self.revive(
                    session, self.router, "the router", self.endpoint, lambda: self.restart_router(resolved)):
                return "router-died"
            if not self.relays_up(session, resolved):
                return "router-died"
            if tr is not None and not tr.alive():
                # the tracker has exited: its last samples are in flight; give them a moment
                progress.tracker_done.wait(3.0)
                return "finished" if tr.proc.returncode == 0 else "tracker-died"
            for c in self.children:
                if c.name.startswith("agent-") and not c.alive() and c.name not in seen_dead:
                    seen_dead.add(c.name)
                    self.died[c.name] = c.proc.returncode
                    self.event(session, "fault", f"{c.name} exited with code {c.proc.returncode}")
            if self.exp.criterion.stop_on_pass and progress.passed_and_held():
                return "passed"
            alive = len(agents.snapshot())
            now = time.monotonic()
            wall = now - started
            if tty:
                cols = shutil.get_terminal_size((80, 24)).columns - 1  # never wrap: one line, redrawn
                print("\r" + progress.line(alive, wall, cols).ljust(cols), end="", file=self.out, flush=True)
            elif now - last_print >= 5.0:
                self.say(progress.line(alive, wall))
                last_print = now

    def execute(self) -> int:
        reason = "not started"
        progress = Progress(self.exp, self.run)
        mcap_path = self.folder / "run.mcap"
        try:
            resolved = self.write_run_files()
            self.say(f"run {self.run}: {len(self.ids)} robots, {self.exp.topology.kind} graph, {self.exp.law.label}"
                     f"{' + avoidance' if self.exp.avoidance.enabled else ''}"
                     f"{' + safety filter' if self.exp.safety.enabled else ''}, {self.exp.clock.mode}, "
                     f"{self.exp.duration_s:g} s -> {self.folder}")
            if self.opts.fork_agents and self.local_agents:  # its imports overlap the router's start
                self.forks = ForkServer(self.folder / "logs", law=self.exp.law)
            reason = self._execute(resolved, progress)
        finally:
            try:
                stop_all(self.children, self.opts.grace_s)
                if self.forks is not None:
                    self.forks.close()
            finally:
                # per-run secrets are of no use once the run is over, wherever it ended
                shutil.rmtree(self.secrets, ignore_errors=True)
        try:
            return self.report(mcap_path, reason, progress)
        finally:
            if self.recorder is not None:
                self.recorder.reap()

    def _execute(self, resolved: Path, progress: Progress) -> str:
        locators = self.start_router(resolved, self.listen)
        self.endpoint = self._connectable(locators)
        self.start_relays(resolved, locators)
        (self.folder / "run.json").write_text(json.dumps({"run": self.run, "endpoints": locators,
                                                          "relays": self.relay_endpoints, "tls": self.opts.tls}))
        ident = transport.load_identity(self.cred(acl.SUPERVISOR))
        session = zenoh.open(transport.client_config([self.endpoint], ident, self.opts.zenoh_config))
        reason = "not started"
        live = observer = None
        try:
            self.recorder = recorder = self.start_recorder(session)
            try:
                live_ctx = foxglove.Context() if self.opts.live else None
                live = serve(live_ctx, *self.opts.live) if self.opts.live else None
                observer = Observer(session, self.run, progress,
                                    Viewer(spec_for(self.exp, progress.sample_series), live_ctx, self.start_ns, sink=recorder.send_view))
                service = ConfigService(session, self.exp, self.run)
            except BaseException:
                self.end_recording(session, observer, live, "not started")
                raise
            agents = transport.TokenWatch(session, keys.all_robots(self.run, "alive"))
            tracker = transport.TokenWatch(session, keys.tracker_alive(self.run))
            try:
                if self.external:
                    advertised = self.advertise or self.endpoint
                    what = ("its TLS bundle folder (key, cert and CA of this run)" if self.opts.tls
                            else "its credentials file")
                    self.say(f"router listening on {locators}; start these on their hosts "
                             f"(copy each one {what} first, keeping mode 0600):")
                    for cmd in self.commands_for_hosts(advertised):
                        self.say("  " + cmd)
                self.start_processes(self.endpoint, agents)
                self.wait_tokens(agents, tracker)
                if self.stop.is_set():  # interrupted while starting: stop now, not after the first ticks
                    self.say("interrupted while the processes started; stopping them")
                    reason = "interrupted"
                    return reason
                if self.exp.criterion_kind() != "none":  # measured while the processes started
                    self.say(describe(progress.tolerances.as_dict(), self.exp.criterion_kind()))
                    if progress.tolerance_error:
                        self.say(f"the tracker's calibration failed ({progress.tolerance_error}): judged by the "
                                 f"paper's tolerances")
                self.event(session, "started", f"all {len(self.ids)} robots alive")
                self.say(f"all {len(self.ids)} agents and the tracker are alive")
                self.cpu_at_start = host_cpu.snapshot()
                reason = self.watch(progress, agents, session, recorder, resolved, tracker)
                if self.out.isatty():
                    print(file=self.out)
                ran = (progress.tracker_final or {}).get("ticks")
                if reason in ("finished", "passed") and ran:
                    # the live agents' answers to the last tick are on their way: record them too
                    up = agents.snapshot()
                    answering = [rid for rid in self.ids if keys.alive(self.run, rid) in up]
                    recorder.wait_answered(int(ran) - 1, answering, ANSWERS_DRAIN_S)
            finally:
                stop_all([c for c in self.children if not c.name.startswith("router")], self.opts.grace_s)
                # the tracker's last event closes the record of its ticks; let it land, and the
                # ticks still on their way to the recorder with it
                progress.tracker_done.wait(2.0 if reason in ("finished", "passed", "interrupted") else 0.0)
                ran = (progress.tracker_final or {}).get("ticks")
                if ran is not None and reason != "recorder-died":
                    recorder.wait_recorded(int(ran), RECORD_STALL_S)
                agents.close()
                tracker.close()
                service.close()
                self.end_recording(session, observer, live, reason)
        finally:
            session.close()
        return reason
