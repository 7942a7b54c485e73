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
import time
from dataclasses import dataclass, field
from pathlib import Path

import foxglove
import zenoh

from fleet.config import Experiment
from fleet.analysis.tolerances import describe
from fleet.errors import StartupError
from fleet.run import host_cpu
from fleet.run.children import stop_all
from fleet.run.config_service import ConfigService
from fleet.run.context import RunContext
from fleet.run.launch import Launcher
from fleet.run.observer import Observer
from fleet.run.progress import Progress
from fleet.run.recorder.link import RecorderProcess, Recording
from fleet.run.reporting import Reporting
from fleet.run.router import WILDCARDS, endpoint_host, make_secrets
from fleet.run.routers import Routers
from fleet.view.live import serve
from fleet.view.viewer import Viewer, spec_for
from fleet.wire import acl, keys, transport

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


class Supervisor:
    """A run, composed of its parts: the context they share (fleet.run.context), the routers,
    the launch of the processes, the recording and the report."""

    def __init__(self, exp: Experiment, config_text: bytes, opts: RunOptions):
        self.ctx = ctx = RunContext(exp, config_text, opts)
        self.routers = Routers(ctx)
        if opts.tls and ctx.external and self.routers.advertise is None and any(
                endpoint_host(ep) in WILDCARDS for ep in self.routers.listen):
            raise StartupError("mutual TLS across hosts: give --advertise tls/HOST:PORT, the address the other "
                               "hosts dial (it goes in the router's certificate)")
        self.launch = Launcher(ctx, self.routers)
        self.recording = Recording(ctx)
        self.reports = Reporting(ctx, self.routers, self.recording)

    # -- set up
    def write_run_files(self) -> Path:
        ctx = self.ctx
        resolved = ctx.folder / "resolved.json"
        try:
            ctx.folder.mkdir(parents=True, exist_ok=True)
            (ctx.folder / "experiment.yaml").write_bytes(ctx.config_text)
            resolved.write_text(ctx.exp.model_dump_json(indent=2))
        except OSError as exc:  # exit 2, one line: nothing has started yet
            raise StartupError(f"--out {ctx.folder}: cannot write the run folder: {exc.strerror}") from None
        r = self.routers
        hosts = [endpoint_host(ep) for ep in r.listen + ([r.advertise] if r.advertise else [])]
        make_secrets(ctx.exp, ctx.secrets, ctx.opts.tls, hosts, r.n_relays)
        return resolved

    # -- run
    def watch(self, progress: Progress, agents: transport.TokenWatch, session: zenoh.Session,
              recorder: RecorderProcess, resolved: Path, tracker: transport.TokenWatch | None = None) -> str:
        """Wait for the end; return why: finished | passed | interrupted | tracker-died |
        router-died | recorder-died | tracker-gone (an external tracker left without its
        'finished' event reaching us)."""
        ctx, routers = self.ctx, self.routers
        tty = ctx.out.isatty()
        last_print = 0.0
        started = time.monotonic()
        seen_dead: set[str] = set()
        tracker_gone_since: float | None = None
        while True:
            # refresh period of the progress line; the tracker's 'finished' ends the wait at once
            progress.tracker_done.wait(0.25)
            if ctx.stop.is_set():
                return "interrupted"
            tr = ctx.child("tracker")
            if progress.tracker_done.is_set():
                return "finished"
            if tr is None and tracker is not None:
                # a tracker on another host: we have only its token. Gone for longer than a
                # router restart lasts, it has ended (or died); the verdict judges the recording
                if keys.tracker_alive(ctx.run) in tracker.snapshot():
                    tracker_gone_since = None
                elif tracker_gone_since is None:
                    tracker_gone_since = time.monotonic()
                elif time.monotonic() - tracker_gone_since > TRACKER_GONE_S:
                    ctx.faults.append("the tracker's token went away without its 'finished' event arriving")
                    return "tracker-gone"
            if not recorder.alive():
                ctx.faults.append(f"the recorder stopped: {recorder.failure}")
                return "recorder-died"
            if routers.router is not None and not routers.router.alive() and not routers.revive(
                    session, routers.router, "the router", routers.endpoint,
                    lambda: routers.restart_router(resolved)):
                return "router-died"
            if not routers.relays_up(session, resolved):
                return "router-died"
            if tr is not None and not tr.alive():
                # the tracker has exited: its last samples are in flight; give them a moment
                progress.tracker_done.wait(3.0)
                return "finished" if tr.proc.returncode == 0 else "tracker-died"
            for c in ctx.children:
                if c.name.startswith("agent-") and not c.alive() and c.name not in seen_dead:
                    seen_dead.add(c.name)
                    ctx.died[c.name] = c.proc.returncode
                    ctx.event(session, "fault", f"{c.name} exited with code {c.proc.returncode}")
            if ctx.exp.criterion.stop_on_pass and progress.passed_and_held():
                return "passed"
            alive = len(agents.snapshot())
            now = time.monotonic()
            wall = now - started
            if tty:
                cols = shutil.get_terminal_size((80, 24)).columns - 1  # never wrap: one line, redrawn
                print("\r" + progress.line(alive, wall, cols).ljust(cols), end="", file=ctx.out, flush=True)
            elif now - last_print >= 5.0:
                ctx.say(progress.line(alive, wall))
                last_print = now

    def execute(self) -> int:
        ctx, exp = self.ctx, self.ctx.exp
        reason = "not started"
        progress = Progress(exp, ctx.run)
        mcap_path = ctx.folder / "run.mcap"
        try:
            resolved = self.write_run_files()
            ctx.say(f"run {ctx.run}: {len(ctx.ids)} robots, {exp.topology.kind} graph, {exp.law.label}"
                    f"{' + avoidance' if exp.avoidance.enabled else ''}"
                    f"{' + safety filter' if exp.safety.enabled else ''}, {exp.clock.mode}, "
                    f"{exp.duration_s:g} s -> {ctx.folder}")
            self.launch.start_forks()
            reason = self._execute(resolved, progress)
        finally:
            try:
                stop_all(ctx.children, ctx.grace_s)
                self.launch.close()
            finally:
                # per-run secrets are of no use once the run is over, wherever it ended
                shutil.rmtree(ctx.secrets, ignore_errors=True)
        try:
            return self.reports.report(mcap_path, reason, progress)
        finally:
            if self.recording.recorder is not None:
                self.recording.recorder.reap()

    def _execute(self, resolved: Path, progress: Progress) -> str:
        ctx, exp, routers = self.ctx, self.ctx.exp, self.routers
        locators = routers.start_router(resolved, routers.listen)
        routers.endpoint = endpoint = routers.connectable(locators)
        routers.start_relays(resolved, locators)
        (ctx.folder / "run.json").write_text(json.dumps({"run": ctx.run, "endpoints": locators,
                                                         "relays": routers.relay_endpoints, "tls": ctx.opts.tls}))
        ident = transport.load_identity(ctx.cred(acl.SUPERVISOR))
        session = zenoh.open(transport.client_config([endpoint], ident, ctx.opts.zenoh_config))
        reason = "not started"
        live = observer = None
        try:
            recorder = self.recording.start(session, endpoint)
            try:
                live_ctx = foxglove.Context() if ctx.opts.live else None
                live = serve(live_ctx, *ctx.opts.live) if ctx.opts.live else None
                observer = Observer(session, ctx.run, progress,
                                    Viewer(spec_for(exp, progress.sample_series), live_ctx, self.recording.start_ns,
                                           sink=recorder.send_view))
                service = ConfigService(session, exp, ctx.run)
            except BaseException:
                self.recording.end(session, observer, live, "not started")
                raise
            agents = transport.TokenWatch(session, keys.all_robots(ctx.run, "alive"))
            tracker = transport.TokenWatch(session, keys.tracker_alive(ctx.run))
            try:
                if ctx.external:
                    advertised = routers.advertise or endpoint
                    what = ("its TLS bundle folder (key, cert and CA of this run)" if ctx.opts.tls
                            else "its credentials file")
                    ctx.say(f"router listening on {locators}; start these on their hosts "
                            f"(copy each one {what} first, keeping mode 0600):")
                    for cmd in self.launch.commands_for_hosts(advertised):
                        ctx.say("  " + cmd)
                self.launch.start_processes(endpoint, agents, recorder.child.pid)
                self.launch.wait_tokens(agents, tracker)
                if ctx.stop.is_set():  # interrupted while starting: stop now, not after the first ticks
                    ctx.say("interrupted while the processes started; stopping them")
                    reason = "interrupted"
                    return reason
                if exp.criterion_kind() != "none":  # measured while the processes started
                    ctx.say(describe(progress.tolerances.as_dict(), exp.criterion_kind()))
                    if progress.tolerance_error:
                        ctx.say(f"the tracker's calibration failed ({progress.tolerance_error}): judged by the "
                                f"paper's tolerances")
                ctx.event(session, "started", f"all {len(ctx.ids)} robots alive")
                ctx.say(f"all {len(ctx.ids)} agents and the tracker are alive")
                ctx.cpu_at_start = host_cpu.snapshot()
                reason = self.watch(progress, agents, session, recorder, resolved, tracker)
                if ctx.out.isatty():
                    print(file=ctx.out)
                ran = (progress.tracker_final or {}).get("ticks")
                if reason in ("finished", "passed") and ran:
                    # the live agents' answers to the last tick are on their way: record them too
                    up = agents.snapshot()
                    answering = [rid for rid in ctx.ids if keys.alive(ctx.run, rid) in up]
                    recorder.wait_answered(int(ran) - 1, answering, ANSWERS_DRAIN_S)
            finally:
                if "tracker" in ctx.external and reason not in ("finished", "tracker-died", "tracker-gone"):
                    ctx.event(session, "stop", reason)  # a tracker on another host: no signal of ours reaches it
                stop_all([c for c in ctx.children if not c.name.startswith("router")], ctx.grace_s)
                # the tracker's last event closes the record of its ticks; let it land, and the
                # ticks still on their way to the recorder with it
                progress.tracker_done.wait(2.0 if reason in ("finished", "passed", "interrupted") else 0.0)
                ran = (progress.tracker_final or {}).get("ticks")
                if ran is not None and reason != "recorder-died":
                    recorder.wait_recorded(int(ran), RECORD_STALL_S)
                agents.close()
                tracker.close()
                service.close()
                self.recording.end(session, observer, live, reason)
        finally:
            session.close()
        return reason
