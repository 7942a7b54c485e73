"""The tracker emulator's Zenoh node: publishes fused poses/positions/truth each tick and
applies commands. Thin shell around tracker_sim.core.TrackerCore; the clocks (lockstep,
realtime) and the commands they take are tracker_sim.clocks."""

from __future__ import annotations

import math
import queue
import sys
import threading
import time

import numpy as np
import zenoh

from fleet.control.bodies import ARENA, contact_detail
from fleet.control.sensing import seen_by, switches
from fleet.wire import keys
from fleet.config import Experiment
from fleet.wire import batch
from fleet.wire.messages import MAX_DETAIL, WORLD_NOT_STARTED, Clock, Event, encode
from fleet.wire.transport import TokenWatch, declare_keys, flush, undeclare_keys
from tracker_sim.clocks import Clocks
from tracker_sim.core import TrackerCore

COUNT_EVERY_S = 1.0  # sim seconds between 'counts' events
MAX_TOLD = 20  # contacts told one by one; the rest are counted


FLUSH_S = 60.0  # the longest the tracker waits for its last ticks to reach the router (wait_before_close)
STOP_FLUSH_S = 2.0  # the same after a stop


class TrackerNode(Clocks):
    def __init__(self, session: zenoh.Session, exp: Experiment, run: str, stop: threading.Event,
                 wait_agents_s: float = 30.0, log=None):
        self.s = session
        self.log = log or (lambda msg: print(f"tracker: {msg}", file=sys.stderr, flush=True))
        self.core = TrackerCore(exp, log=self.log)
        self.world = self.core.world
        self._captures: dict[int, np.ndarray] = {}  # live: tick -> newest fix capture each pose held
        self._answer = np.full(len(self.core.ids), np.nan)  # live: capture behind each robot's newest command
        self.latency_ms: list[float] = []  # live: fix capture -> the cmd_vel it led to [ms]
        if self.world.live:  # its ROS 2 traffic, in and out, goes to the recording as it crossed DDS
            self._ros_pubs: dict[str, zenoh.Publisher] = {}
            self.world.record = self._record_ros
        self.exp = self.core.exp
        self.run_id = run
        self.stop = stop
        self.wait_agents_s = wait_agents_s
        self.ids = self.core.ids
        self.inbox: queue.SimpleQueue = queue.SimpleQueue()  # realtime: commands, drained once a tick
        # lockstep: the callback that delivers a tick's last command closes the tick (one wake-up
        # of the main thread a tick, not one a command); the lock guards the core against the
        # callbacks while the main thread publishes and steps
        self.lock = threading.Lock()
        self.collecting: tuple[int, set, set] | None = None  # (tick, answered, pending) while waiting
        self.tick_done = threading.Event()
        self._cmd_keys: dict[str, str] = {}  # cmd key -> robot id, parsed once
        self.counts = {"cmd_malformed": 0, "cmd_foreign": 0, "cmd_late": 0, "cmd_missing": 0, "ticks": 0,
                       "cmd_duplicate": 0, "cmd_future": 0, "cmd_stale": 0, "ticks_replayed": 0, "link_lost": 0,
                       "ticks_overrun": 0, "lag_ms_max": 0, "callback_errors": 0, "supervisor_malformed": 0}
        self.answered: dict[str, int] = {}  # realtime: newest tick each robot has answered
        pub = dict(congestion_control=zenoh.CongestionControl.BLOCK, express=False)
        self.views = self.exp.transport() == "view"
        # keys: pose and position keys per robot; view: one view per robot (its pose and what it sees)
        own = (lambda rid: (session.declare_publisher(keys.view(run, rid), **pub),)) if self.views else (
            lambda rid: (session.declare_publisher(keys.position(run, rid), **pub),
                         session.declare_publisher(keys.pose(run, rid), **pub)))
        self.pubs = {rid: (*own(rid), session.declare_publisher(keys.truth(run, rid), **pub)) for rid in self.ids}
        g = self.exp.graph()
        self.neighbours = {rid: [self.ids[j] for j in g.neighbours(k)] for k, rid in enumerate(self.ids)}
        self._seen_heads = {rid: batch.seen_head(rid) for rid in self.ids}
        self.adjacency = g.adjacency()
        self.seen_before = None
        self._sent: tuple[int, list] | None = None  # the last tick's (seq, [(publisher, payload)]), for a replay
        self.given_up: set[str] = set()  # lockstep: gone mid-run and not back within clock.rejoin_s
        self.started_with: set[str] = set(self.ids)  # the robots alive at the start: missing counts are over these
        if self.exp.sensing is not None:
            self.counts.update(sensing_switches=0, sensing_alone=0)
        self.safety_range = self.exp.safety.range if self.exp.safety.enabled else None
        self.contacts_told = 0  # contacts reported one by one on tracker/events (the first MAX_TOLD)
        self.clock_pub = session.declare_publisher(keys.clock(run), **pub)
        self.events_pub = session.declare_publisher(keys.tracker_events(run), **pub)
        self._live, self._live_version = frozenset(), -1  # Clocks.live_robots' cache
        self.agents = TokenWatch(session, keys.all_robots(run, "alive"))
        self.alive_keys = {keys.alive(run, rid): rid for rid in self.ids}
        self._declared = declare_keys(session, [keys.cmd(run, rid) for rid in self.ids])  # cached routes
        self.sub = session.declare_subscriber(keys.all_robots(run, "cmd"), self._on_cmd)
        self.told = session.declare_subscriber(keys.supervisor_events(run), self._on_supervisor)
        self.token = session.liveliness().declare_token(keys.tracker_alive(run))

    def event(self, kind: str, detail: str = "", counts=None, t=None) -> None:
        msg = Event(source="tracker", kind=kind, t=self.core.t if t is None else t, detail=detail[:MAX_DETAIL],
                    counts=counts or {})
        self.events_pub.put(encode(msg))

    def _record_ros(self, topic: str, type_name: str, data: bytes) -> None:
        pub = self._ros_pubs.get(topic)
        if pub is None:
            pub = self._ros_pubs[topic] = self.s.declare_publisher(
                keys.ros2(self.run_id, type_name, topic), congestion_control=zenoh.CongestionControl.BLOCK)
        pub.put(data)

    def answered_tick(self, rid: str, seq: int) -> None:
        """live: robot rid's command answers tick seq; its cmd_vel goes out at the next step."""
        cap = self._captures.get(seq)
        if cap is not None and math.isfinite(cap[self.core.index[rid]]):
            self._answer[self.core.index[rid]] = cap[self.core.index[rid]]

    def sent_commands(self) -> None:
        """live, right after the step sent the commands: the latency of each new answer."""
        now_t = (time.time_ns() - self.world.t0_ns) / 1e9
        fresh = np.isfinite(self._answer)
        self.latency_ms.extend(((now_t - self._answer[fresh]) * 1000).tolist())
        self._answer[:] = np.nan

    def latency_counts(self) -> dict[str, int]:
        if not self.latency_ms:
            return {}
        p50, p99 = np.percentile(self.latency_ms, [50, 99])
        return {"fix_to_cmd_ms_p50": int(round(p50)), "fix_to_cmd_ms_p99": int(round(p99)),
                "fix_to_cmd_samples": len(self.latency_ms)}

    def tell_world(self) -> None:
        """The world's faults (a robot whose sensors went quiet) on tracker/events."""
        if not self.world.live:
            return
        while self.world.faults:
            self.event("fault", self.world.faults.pop(0))
        while self.world.warnings:
            self.event("warning", self.world.warnings.pop(0))

    def tell_contacts(self) -> None:
        """Each new contact as a fault on tracker/events (its time, the pair), the first
        MAX_TOLD of them; the count goes on in the counts."""
        b = self.core.bodies
        while self.contacts_told < min(len(b.contacts), MAX_TOLD):
            c = b.contacts[self.contacts_told]
            other = "arena" if c.b == ARENA else self.ids[c.b]
            self.event("fault", contact_detail(self.ids[c.a], other, c.t, c.distance, self.exp.robots.radius), t=c.t)
            self.contacts_told += 1

    def near_now(self, seen_by: dict[str, list[str]]) -> dict[str, list[str]]:
        """The proximity sensor (safety on): for each robot, the other robots within
        safety.range of it on the true poses, in id order, those its view does not list already."""
        st = self.core.state[:, :2]
        d = np.hypot(*(st[:, None, :] - st[None, :, :]).transpose(2, 0, 1))
        close = (d <= self.safety_range) & ~np.eye(len(self.ids), dtype=bool)
        out = {}
        for k, rid in enumerate(self.ids):
            listed = set(seen_by[rid])
            out[rid] = [self.ids[j] for j in np.flatnonzero(close[k]) if self.ids[j] not in listed]
        return out

    def all_counts(self) -> dict[str, int]:
        live = {"cpu_ms": int(time.process_time() * 1000)} if self.world.live else {}
        return {**self.counts, **self.core.counts, **self.latency_counts(), **live}

    def seen_now(self, replay: bool) -> dict[str, list[str]]:
        """Whom each robot sees this tick: its graph neighbours, or (sensing) those of them its
        camera sees now, judged on the true poses (fleet.control.sensing), in id order."""
        sn = self.exp.sensing
        if sn is None:
            return self.neighbours
        st = self.core.state
        a = seen_by(sn, self.adjacency, st[:, :2], st[:, 2])
        if not replay:
            if self.seen_before is not None:
                self.counts["sensing_switches"] += int(switches(self.seen_before, a))
            self.counts["sensing_alone"] += int(np.sum(a.sum(axis=1) == 0))
            self.seen_before = a
        return {rid: [self.ids[j] for j in np.flatnonzero(a[k])] for k, rid in enumerate(self.ids)}

    def publish_tick(self, replay: bool = False) -> None:
        """Publish tick k's views or poses and positions, truth and clock. A replay (after a
        router outage) puts the very bytes of the tick's first publication again: commands
        applied meanwhile must not change what the recording says of tick k."""
        c = self.core
        seq = c.tick
        if replay and self._sent is not None and self._sent[0] == seq:
            for pub, payload in self._sent[1]:
                pub.put(payload)
            self.counts["ticks_replayed"] += 1
            return
        t = c.t
        out = []
        c.observe()  # a live world: the EKF brought to now from what its sensors reported
        self.tell_world()
        ests = c.estimates()
        truths = c.truths()
        if self.world.live:
            self._captures[seq] = c.newest_capture.copy()  # what this tick's poses hold, for the latency
            self._captures.pop(seq - 100, None)
        seen_by = self.seen_now(replay)
        near = self.near_now(seen_by) if self.safety_range is not None else None
        # every float of the tick through one serializer call, the payloads spliced from them
        # (fleet.wire.batch: the bytes encode() of each model gives): t, then per robot its
        # estimate (x, y, theta, 9 of cov) and its truth (x, y, theta, v, omega)
        flat = [t]
        for e, tr in zip(ests, truths):
            flat += (e.x, e.y, e.theta, *e.cov, *tr)
        tok = batch.floats(flat)
        tb, sb = tok[0], b"%d" % seq
        at = [(rid, 1 + 17 * k) for k, rid in enumerate(self.ids)]  # each robot's first float in tok
        # each robot's position once per tick, shared by every view that lists it (n, not n^2, entries)
        as_seen = {rid: batch.seen_entry(self._seen_heads[rid], tok[o], tok[o + 1]) for rid, o in at} \
            if self.views else {}
        for rid, o in at:
            xyth, cov = tok[o:o + 3], tok[o + 3:o + 12]
            if self.views:
                p_view, p_truth = self.pubs[rid]
                out.append((p_view, batch.view(sb, tb, xyth, cov, [as_seen[j] for j in seen_by[rid]],
                                               [as_seen[j] for j in near[rid]] if near is not None else ())))
            else:
                p_pos, p_pose, p_truth = self.pubs[rid]
                out.append((p_pos, batch.position(sb, tb, xyth[0], xyth[1])))
                out.append((p_pose, batch.pose(sb, tb, xyth, cov)))
            out.append((p_truth, batch.truth(tb, tok[o + 12:o + 17])))
        out.append((self.clock_pub, encode(Clock(seq=seq, t=t))))
        for pub, payload in out:
            pub.put(payload)
        if self.world.live:
            self.world.after_views(t, ests)
        self._sent = (seq, out)
        self.counts["ticks_replayed" if replay else "ticks"] += 1

    def _maybe_counts(self) -> None:
        every = max(1, int(round(COUNT_EVERY_S / self.core.dt)))
        if self.core.tick % every == 0:
            self.event("counts", counts=self.all_counts())

    def run(self) -> dict[str, int]:
        self.event("started", f"{len(self.ids)} robots, {self.exp.clock.mode}, world {self.exp.world.kind}")
        try:
            self.wait_for_agents()
            if self.exp.clock.mode == "lockstep":
                self.run_lockstep()
            elif not self.world.live or self.start_world():
                self.run_realtime()
        finally:
            if self.world.live:  # the run's end, a stop, a dead supervisor, an error: every robot at zero
                self.world.stop_all()
                self.tell_world()  # a stop that reached no base is said before the run's last event
        counts = self.all_counts()
        stopped = self.stop.is_set()
        self.event("finished" if not stopped else "stopped", counts=counts)
        # a stop (a signal, or the supervisor gone: nobody may answer the flush) waits briefly
        self.flush(STOP_FLUSH_S if stopped else FLUSH_S)
        return counts

    def start_world(self) -> bool:
        """A live world: wait until every robot can be seen and commanded (its fix, odometry and
        base, nobody else on its cmd_vel, its clocks in bounds), then start every track there.
        Anything that keeps the run from starting is a fault a problem (ros2_ready.problems,
        the lines `fleet doctor` prints) and nothing is commanded: the verdict is refused."""
        cfg = self.exp.world.ros2
        started = time.monotonic()
        problems = self.world.wait_ready(cfg.start_timeout_s, self.stop)
        self.tell_world()
        if self.stop.is_set():
            return False
        if problems:  # one fault a problem, then what it means: nothing moved (fleet doctor tells the same)
            for line in problems:
                self.event("fault", WORLD_NOT_STARTED + line)
            self.event("fault", WORLD_NOT_STARTED + f"nothing was commanded ({len(problems)} problem"
                                                    f"{'s' if len(problems) > 1 else ''} above, judged after "
                                                    f"{time.monotonic() - started:.1f} s; `fleet doctor CONFIG` "
                                                    f"shows every robot's topics)")
            self.core.counts["world_refused"] = len(problems)
            return False
        self.core.start_live()
        return True

    def flush(self, timeout_s: float = FLUSH_S) -> bool:
        """Wait until this run's last ticks have left for the router. Behind a slow link (a
        recorder catching up holds the router back, which holds this Zenoh session back) they can be
        seconds behind: closing the session sooner drops them (the last 110 ticks of a run that
        fell behind were missing from its recording with 2 s, docs/benchmarks.md)."""
        return flush(self.s, keys.tracker_config(self.run_id), timeout_s)

    def close(self) -> None:
        if self.world.live:
            self.world.close()
        self.token.undeclare()
        self.sub.undeclare()
        self.told.undeclare()
        undeclare_keys(self.s, self._declared)
        self.agents.close()
