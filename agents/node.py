"""The agent's Zenoh node: its own pose and its neighbours' positions in, its command out.

It subscribes to exactly fleet/<run>/robot/<id>/pose and fleet/<run>/robot/<j>/position for
each neighbour j (transport 'keys'), or to fleet/<run>/robot/<id>/view alone (transport
'view': the tick in one message), nothing else. With sensing, the neighbours of a tick are
those its view lists (directed, switching): tracks are created and expired as they come and
go. A tick is answered once every neighbour's position of that stamp is in, or after a short
wait with whatever is fresh.

The agent acts where the sample lands: the callback that completes a tick decodes, estimates,
decides and publishes (under one lock: callbacks of different keys may run on different zenoh
threads), so a tick costs no hand-off to another thread. The main thread keeps the timers: a
partial tick's deadline, the own-pose watchdog, the tracker's grace. A callback that raises is
counted (callback_errors) and logged, never silent, and the agent goes on.
"""

from __future__ import annotations

import sys
import threading
import time
import traceback

import zenoh

from agents.estimator import VisualEstimator, samples_for
from agents.policy import Decision, decide, decide_custom, stop as stop_decision
from fleet.control import custom
from fleet.control.deadlocks import Deadlocks
from fleet.control.safety import Barrier, filter_one
from fleet.wire import keys
from fleet.wire.acl import EVENT_HZ
from fleet.errors import ConfigError, MessageError, StartupError
from fleet.wire.messages import MAX_DETAIL, AgentConfig, Cmd, Event, Pose, Position, View, decode, encode, view_bytes
from fleet.wire.transport import TokenWatch

TRACKER_GRACE_S = 10.0  # longer than a Wi-Fi drop the link survives (lease 3 s + reconnect)
EVENT_GAP_S = 1.0 / EVENT_HZ + 0.01  # [s] the router's rate cap on an events key, and a margin
IDLE_S = 0.5  # the longest the agent blocks with nothing due: how soon it notices a stop or the tracker leaving


class AgentNode:
    def __init__(self, session: zenoh.Session, cfg: AgentConfig, stop: threading.Event, log=None):
        self.s = session
        self.cfg = cfg
        self.stop = stop
        self.log = log or (lambda m: print(f"agent {cfg.id}: {m}", file=sys.stderr, flush=True))
        run, rid = cfg.run, cfg.id
        self.est = VisualEstimator(cfg.neighbours, cfg.derivative_window_s, cfg.stale_s, switching=cfg.sensing,
                                   keep=samples_for(cfg.derivative_window_s, cfg.stale_s, cfg.pose_hz))
        self.seen_at: dict[float, tuple[str, ...]] = {}  # sensing: who the view of each stamp lists
        self.lock = threading.Lock()  # the node's state: callbacks (any zenoh thread) and the timers
        self.wake = threading.Event()  # a callback left a tick pending (or a stop came): the timers have a deadline
        if hasattr(stop, "also_wakes"):  # a stop ends the timers' sleep at once
            stop.also_wakes(self.wake)
        self.closed = False
        self.counts = {"poses": 0, "positions": 0, "malformed": 0, "off_clock": 0, "commands": 0,
                       "safe_commands": 0, "singular": 0, "skipped_ticks": 0, "partial_ticks": 0,
                       "stale_pose_stops": 0, "replayed_answers": 0, "foreign_seen": 0, "callback_errors": 0}
        if cfg.sensing:
            self.counts.update(seen=0, alone_ticks=0)
        self.law_fn = None  # a custom law's callable (fleet.control.custom), checked against its sha256
        if cfg.law.name == "custom":
            try:
                self.law_fn = custom.load(cfg.law)
            except ConfigError as exc:
                raise StartupError(f"agent {rid}: {exc}") from None
            self.counts.update(law_error=0, law_nonfinite=0)
        # the safety filter (fleet.control.safety): on the own fused pose and the positions the
        # view of the same tick lists (neighbours and the proximity sensor's robots)
        self.barrier = (Barrier.make(cfg.safety, cfg.radius, cfg.speed, cfg.pose_hz, cfg.latency_s,
                                     None if cfg.arena is None else cfg.arena.area, cfg.omega_max, cfg.law)
                        if cfg.safety.enabled else None)
        self.surroundings: tuple[float, tuple, list] | None = None  # (t, own (x, y, theta), others' (x, y))
        self.deadlocks = None
        if self.barrier is not None:
            self.counts.update(safety_active=0, safety_infeasible=0, safety_near=0)
            # from what this robot knows: its law's speed and the speed its filter let it drive
            self.deadlocks = Deadlocks(1, self.barrier.tau, self.barrier.deadlock_s)
        pub = dict(congestion_control=zenoh.CongestionControl.BLOCK, express=False)
        self.cmd_pub = session.declare_publisher(keys.cmd(run, rid), **pub)
        self.events_pub = session.declare_publisher(keys.robot_events(run, rid), **pub)
        if cfg.transport == "view":
            self.view_bytes = view_bytes(cfg.robots - 1 if cfg.safety.enabled else len(cfg.neighbours))
            self.neighbour_set = set(cfg.neighbours)
            self.subs = [session.declare_subscriber(
                keys.view(run, rid), lambda s: self.on_sample("view", None, s))]
        else:
            self.subs = [session.declare_subscriber(keys.pose(run, rid), lambda s: self.on_sample("pose", None, s))]
            for j in cfg.neighbours:
                self.subs.append(session.declare_subscriber(
                    keys.position(run, j), lambda s, j=j: self.on_sample("position", j, s)))
        self.tracker = TokenWatch(session, keys.tracker_alive(run))
        self.tracker_gone_since: float | None = None
        # the token last: whoever sees it may rely on the subscriptions being in place
        self.token = session.liveliness().declare_token(keys.alive(run, rid))
        self.omega_self = 0.0
        self.pending: tuple[int, float] | None = None
        self.pending_since = 0.0
        self.last_pose_wall = time.monotonic()
        self.stale_set: tuple[str, ...] = ()
        self.stopped_for_stale = False
        self._last_event = float("-inf")
        self.last_seq = 0  # tick of the newest own pose
        self.last_cmd: bytes | None = None  # the answer to tick last_answered, as sent
        self.last_answered = -1
        self.complete_t: float | None = None  # the stamp of the newest view that completed its tick by itself
        self.wakes_at = 0.0  # when the main thread wakes by itself (monotonic); 0: not yet asleep

    def on_clock(self, seq: int, t: float) -> bool:
        """A stamp the tracker could have made: t = seq / pose_hz, within the run. A pose from
        far in the future would make this agent answer with a command from the future."""
        dt = 1.0 / self.cfg.pose_hz
        return 0.0 <= t <= self.cfg.duration_s + dt and abs(t - seq * dt) <= 1e-6 * max(1.0, t)

    @property
    def wait_s(self) -> float:
        """How long to wait for the neighbours' positions of a tick (wall seconds)."""
        if self.cfg.clock == "lockstep":
            # every position of the tick is on its way (the tracker sent them all before waiting):
            # wait for them, whatever the link delays, or lockstep would not be deterministic
            return 0.5 * self.cfg.tick_timeout_s
        return 0.5 / (self.cfg.pose_hz * self.cfg.time_scale)

    def event(self, kind: str, detail: str = "", t=None) -> None:
        # the router drops a put on this key that follows the last one by less than 1/EVENT_HZ
        # (its rate cap): space a lifecycle step out from the one before (a schedule, not a wait
        # for state), or 'stopped' right after a warning never reaches the recording
        if kind in ("started", "stopped"):
            time.sleep(max(0.0, self._last_event + EVENT_GAP_S - time.monotonic()))
        self._last_event = time.monotonic()
        self.events_pub.put(encode(Event(source=f"agent/{self.cfg.id}", kind=kind, t=t, detail=detail[:MAX_DETAIL],
                                         counts=self.all_counts())))

    def all_counts(self) -> dict[str, int]:
        """What this agent counted (its estimator's and its deadlocks' too), read when sent, not
        kept up to date every tick."""
        out = {**self.counts, **self.est.counts}
        if self.deadlocks is not None:
            dl = self.deadlocks.summary()  # counts are integers on the wire: milliseconds
            out.update(deadlocks=dl["deadlocks"], deadlock_ms=int(round(1000 * dl["deadlock_s"])),
                       deadlock_longest_ms=int(round(1000 * dl["deadlock_longest_s"])),
                       deadlocked_at_end=dl["deadlocked_at_end"])
        return out

    def on_sample(self, kind: str, rid: str | None, sample: zenoh.Sample) -> None:
        """The zenoh callback: take the sample in and, if it completes a tick, answer it here."""
        try:
            payload = sample.payload.to_bytes()
            with self.lock:
                if self.closed:
                    return
                before = self.pending
                self.handle(kind, rid, payload)
                self.maybe_act()
                # a new tick left partial: its deadline is the main thread's, woken only when
                # that is sooner than it would wake anyway (in lockstep never: a wake-up a tick
                # for each agent, for nothing)
                waiting = (self.pending is not None and self.pending != before
                           and self.pending_since + self.wait_s < self.wakes_at)
            if waiting:
                self.wake.set()
        except Exception:  # noqa: BLE001 - a bug here must not go silent, nor stop the agent
            self.counts["callback_errors"] += 1
            if self.counts["callback_errors"] <= 5:
                self.log("callback failed:\n" + traceback.format_exc())

    def handle(self, kind: str, rid: str | None, payload: bytes) -> None:
        try:
            if kind == "view":
                self._on_view(decode(View, payload, self.view_bytes))
            elif kind == "pose":
                self._on_pose(decode(Pose, payload))
            else:
                q = decode(Position, payload)
                self.counts["positions"] += 1
                if not self.on_clock(q.seq, q.t):
                    self.counts["off_clock"] += 1
                    return
                self.est.add_neighbour(rid, q.t, q.x, q.y)
        except MessageError as exc:
            self.counts["malformed"] += 1
            if self.counts["malformed"] <= 10:  # then only counted
                self.log(f"dropped {kind}: {exc}")

    def _on_view(self, v: View) -> None:
        """A whole tick in one message: the neighbours' positions, then the own pose."""
        if not self.on_clock(v.seq, v.t):
            self.counts["off_clock"] += 1
            return
        seen = []
        est, t = self.est, v.t
        if not est.switching:  # a fixed graph: one track per neighbour, straight into it
            tracks, got, dup = est.tracks, 0, 0
            for s in v.seen:
                track = tracks.get(s.id)
                if track is None:  # not ours to see; the tracker never sends it
                    self.counts["foreign_seen"] += 1
                    continue
                got += 1
                dup += not track.add_finite(t, s.x, s.y)
            self.counts["positions"] += got
            est.counts["duplicate"] += dup
            # every track took a new sample of t (a track takes one a stamp): the tick is complete,
            # known without asking each track again (maybe_act; 49 lookups a tick at n = 50)
            self.complete_t = t if got - dup == len(tracks) else None
        else:
            for s in v.seen:
                if s.id in self.neighbour_set:
                    self.counts["positions"] += 1
                    est.add_neighbour(s.id, t, s.x, s.y)
                    seen.append(s.id)
                else:  # not ours to see; the tracker never sends it
                    self.counts["foreign_seen"] += 1
        if self.barrier is not None:
            self.surroundings = (v.t, (v.x, v.y, v.theta), [(s.x, s.y) for s in v.seen] + [(s.x, s.y) for s in v.near])
        if self.cfg.sensing and v.t not in self.seen_at:
            self.seen_at[v.t] = tuple(dict.fromkeys(seen))
            while len(self.seen_at) > 64:  # only the pending tick's matters
                del self.seen_at[next(iter(self.seen_at))]
        self._on_pose(v)  # a View is a Pose with what the robot sees

    def _on_pose(self, p: Pose) -> None:
        self.counts["poses"] += 1
        if not self.on_clock(p.seq, p.t):
            self.counts["off_clock"] += 1
            return
        if self.est.add_own(p.t, p.x, p.y, p.theta):
            self.last_pose_wall = time.monotonic()
            self.last_seq = p.seq
            self.stopped_for_stale = False
            if self.pending is not None and p.t > self.pending[1]:
                self.counts["skipped_ticks"] += 1
            if self.pending is None or p.t > self.pending[1]:
                self.pending = (p.seq, p.t)
                self.pending_since = time.monotonic()
        elif p.seq == self.last_answered and self.last_cmd is not None:
            # the tracker replays a tick after a router outage: the same answer again
            self.cmd_pub.put(self.last_cmd)
            self.counts["replayed_answers"] += 1

    def maybe_act(self) -> None:
        if self.pending is None:
            return
        seq, t = self.pending
        only = self.seen_at.get(t, ()) if self.cfg.sensing else None
        complete = (only is None and self.complete_t == t) or self.est.has_all(t, only)
        if not complete and time.monotonic() - self.pending_since < self.wait_s:
            return
        if not complete:
            self.counts["partial_ticks"] += 1
        self.pending = None
        if only is not None:  # sensing: neighbours come and go
            self.est.expire(t)
            self.counts["seen"] += len(only)
            self.counts["alone_ticks"] += int(not only)
        meas, stale = self.est.measure(t, self.omega_self, rates=self.cfg.law.wants_rates, only=only)
        if tuple(stale) != self.stale_set:
            self.stale_set = tuple(stale)
            self.event("warning" if stale else "recovered",
                       f"stale neighbours: {list(stale)}" if stale else "all neighbours fresh", t)
        if self.law_fn is not None:
            d = decide_custom(self.cfg, self.law_fn, meas, self.omega_self, t)
            if d.fault is not None:
                self.law_fault(d, t)
        else:
            d = decide(self.cfg, meas, self.omega_self)
        if self.barrier is not None and not d.safe:
            d = self.filtered(t, d)
        self.publish(seq, t, d)

    def law_fault(self, d: Decision, t: float) -> None:
        """A custom law failed this tick (the command is a stop): counted by reason; the first
        one's traceback goes to this agent's log and a warning names it."""
        self.counts[d.fault] += 1
        if self.counts["law_error"] + self.counts["law_nonfinite"] == 1:
            cause = custom.last_traceback()
            self.log(f"law fault at t = {t:.3f} s, robot stopped: {d.reason}" + (f"\n{cause}" if cause else ""))
            self.event("warning", f"{d.fault}: {d.reason}; robot {self.cfg.id} stopped", t)

    def filtered(self, t: float, d: Decision) -> Decision:
        """The law's command through the safety filter: the (v, omega) nearest the law's that no
        pair within range breaks its barrier with (steering: fleet.control.safety); a robot in
        deadlock heads for the open side through the same filter."""
        got = self.surroundings
        if got is None or got[0] != t:  # no view of this tick (cannot happen: the view is the tick)
            return stop_decision("no surroundings for this tick")
        _, (x, y, theta), others = got
        before = int(self.deadlocks.episodes[0])
        f = filter_one(self.barrier, d.v, d.omega, (x, y), theta, others, self.deadlocks)
        self.counts["safety_near"] += f.near
        if int(self.deadlocks.episodes[0]) != before:
            self.event("warning", f"deadlock: stood {self.barrier.deadlock_s:g} s while the law wanted "
                                  f"{d.v:g} m/s; heading for the open side", t)
        if not f.active:
            return d
        self.counts["safety_active"] += 1
        self.counts["safety_infeasible"] += int(f.infeasible)
        return d._replace(v=f.v, omega=f.omega,
                          reason="safety: braked" if f.infeasible else "safety: deadlock" if f.deadlocked else "safety")

    def publish(self, seq: int, t: float, d: Decision) -> None:
        self.last_cmd = encode(Cmd(t=t, seq=seq, v=d.v, omega=d.omega, safe=d.safe))
        self.last_answered = seq
        self.cmd_pub.put(self.last_cmd)
        self.counts["commands"] += 1
        self.counts["safe_commands"] += int(d.safe)
        self.counts["singular"] += int(d.singular)
        self.omega_self = d.omega

    def check_own_pose(self) -> None:
        """realtime: no own pose for stale_s (sim) -> publish a stop once."""
        if self.cfg.clock != "realtime" or self.stopped_for_stale or self.est.own.newest() == float("-inf"):
            return
        if time.monotonic() - self.last_pose_wall > self.cfg.stale_s / self.cfg.time_scale:
            last_t = self.est.own.newest()
            self.publish(self.last_seq, last_t, stop_decision("own pose stale"))
            self.counts["stale_pose_stops"] += 1
            self.stopped_for_stale = True
            self.event("warning", "own pose stale: stop published", last_t)

    def tracker_finished(self) -> bool:
        """True once the tracker, seen before, has been gone for TRACKER_GRACE_S (a router
        restart drops every token for a moment; that is not the end of the run). Seen before
        means ever, not at an earlier look: a short lockstep run can start and end within one
        idle sleep of this loop, and an agent that missed it would wait for ever."""
        key = keys.tracker_alive(self.cfg.run)
        if key in self.tracker.snapshot():
            self.tracker_gone_since = None
            return False
        if not self.tracker.seen(key):
            return False
        if self.tracker_gone_since is None:
            self.tracker_gone_since = time.monotonic()
        return time.monotonic() - self.tracker_gone_since > TRACKER_GRACE_S

    def next_wait(self) -> float:
        """How long the timers may sleep: until the next thing due (a partial tick's deadline,
        the own-pose watchdog, the tracker's grace), at most IDLE_S. Hundreds of agents polling
        every 50 ms kept two cores busy doing nothing (docs/benchmarks.md)."""
        now = time.monotonic()
        due = IDLE_S
        if self.pending is not None:
            due = min(due, self.pending_since + self.wait_s - now)
        if self.cfg.clock == "realtime" and not self.stopped_for_stale and self.est.own.newest() != float("-inf"):
            due = min(due, self.last_pose_wall + self.cfg.stale_s / self.cfg.time_scale - now)
        if self.tracker_gone_since is not None:
            due = min(due, self.tracker_gone_since + TRACKER_GRACE_S - now)
        return max(0.0, due)

    def run(self) -> None:
        """The timers; the ticks are answered in the callbacks (on_sample)."""
        with self.lock:  # its counts are read while callbacks may already run
            self.event("started", f"neighbours {self.cfg.neighbours}")
        while not self.stop.is_set():
            with self.lock:
                if self.tracker_finished():
                    self.log("tracker gone: run over")
                    break
                self.maybe_act()  # a partial tick whose wait is over
                self.check_own_pose()
                wait = self.next_wait()
                self.wakes_at = time.monotonic() + wait
            self.wake.wait(wait)
            self.wake.clear()
        with self.lock:
            self.closed = True  # no callback acts after the agent said it stopped
        self.event("stopped")

    def close(self) -> None:
        self.tracker.close()
        self.token.undeclare()
        for s in self.subs:
            s.undeclare()
