"""The tracker emulator's Zenoh node: publishes fused poses/positions/truth each tick and
applies commands. Thin shell around tracker_sim.core.TrackerCore.

lockstep: publish tick k, wait until every live agent (liveliness token) has answered tick k
or tick_timeout_s passes (late/missing counted), then step. realtime: step against the wall
clock times time_scale, applying the newest command of each robot.
"""

from __future__ import annotations

import queue
import sys
import threading
import time

import zenoh

from fleet.wire import keys
from fleet.config import Experiment
from fleet.errors import KeyError_, MessageError
from fleet.wire.messages import Clock, Cmd, Event, Pose, Position, Truth, decode, encode
from fleet.wire.transport import TokenWatch
from tracker_sim.core import TrackerCore

COUNT_EVERY_S = 1.0  # sim seconds between 'counts' events
WARN_FIRST = 10  # malformed commands reported one by one; the rest are counted


class TrackerNode:
    def __init__(self, session: zenoh.Session, exp: Experiment, run: str, stop: threading.Event,
                 wait_agents_s: float = 30.0, log=None):
        self.s = session
        self.core = TrackerCore(exp)
        self.exp = self.core.exp
        self.run_id = run
        self.stop = stop
        self.wait_agents_s = wait_agents_s
        self.log = log or (lambda msg: print(f"tracker: {msg}", file=sys.stderr, flush=True))
        self.ids = self.core.ids
        self.inbox: queue.SimpleQueue = queue.SimpleQueue()
        self.counts = {"cmd_malformed": 0, "cmd_foreign": 0, "cmd_late": 0, "cmd_missing": 0, "ticks": 0,
                       "cmd_duplicate": 0}
        pub = dict(congestion_control=zenoh.CongestionControl.BLOCK, express=False)
        self.pubs = {
            rid: (session.declare_publisher(keys.position(run, rid), **pub),
                  session.declare_publisher(keys.pose(run, rid), **pub),
                  session.declare_publisher(keys.truth(run, rid), **pub))
            for rid in self.ids
        }
        self.clock_pub = session.declare_publisher(keys.clock(run), **pub)
        self.events_pub = session.declare_publisher(keys.events(run), **pub)
        self.agents = TokenWatch(session, keys.all_robots(run, "alive"))
        self.alive_keys = {keys.alive(run, rid): rid for rid in self.ids}
        self.sub = session.declare_subscriber(keys.all_robots(run, "cmd"), self._on_cmd)
        self.token = session.liveliness().declare_token(keys.tracker_alive(run))

    # -- callbacks: keep short, hand over to the main loop
    def _on_cmd(self, sample: zenoh.Sample) -> None:
        self.inbox.put((str(sample.key_expr), sample.payload.to_bytes()))

    def _decode(self, key: str, payload: bytes):
        """(rid, Cmd) or None; malformed and foreign commands are counted and dropped."""
        try:
            p = keys.parse(key)
        except KeyError_:
            self.counts["cmd_foreign"] += 1
            return None
        if p.robot not in self.core.index or p.run != self.run_id:
            self.counts["cmd_foreign"] += 1
            return None
        try:
            return p.robot, decode(Cmd, payload)
        except MessageError as exc:
            self.counts["cmd_malformed"] += 1
            if self.counts["cmd_malformed"] <= WARN_FIRST:  # then only in the periodic counts
                self.event("warning", f"dropped cmd from {p.robot}: {exc}")
            return None

    def event(self, kind: str, detail: str = "", counts=None) -> None:
        msg = Event(source="tracker", kind=kind, t=self.core.t, detail=detail, counts=counts or {})
        self.events_pub.put(encode(msg))

    def all_counts(self) -> dict[str, int]:
        return {**self.counts, **self.core.counts}

    def publish_tick(self) -> None:
        c = self.core
        seq, t = c.tick, c.t
        for rid in self.ids:
            est = c.estimate(rid)
            x, y, th, v, om = c.truth(rid)
            p_pos, p_pose, p_truth = self.pubs[rid]
            p_pos.put(encode(Position(seq=seq, t=t, x=est.x, y=est.y)))
            p_pose.put(encode(Pose(seq=seq, t=t, x=est.x, y=est.y, theta=est.theta, cov=list(est.cov))))
            p_truth.put(encode(Truth(t=t, x=x, y=y, theta=th, v=v, omega=om)))
        self.clock_pub.put(encode(Clock(seq=seq, t=t)))
        self.counts["ticks"] += 1

    def live_robots(self) -> set[str]:
        return {self.alive_keys[k] for k in self.agents.snapshot() if k in self.alive_keys}

    def _apply(self, rid: str, cmd: Cmd, tick: int | None) -> bool:
        """Apply a command; in lockstep only one answering the current tick. True if it did."""
        if tick is not None and cmd.seq != tick:
            self.counts["cmd_late"] += 1
            return False
        return self.core.set_command(rid, cmd.v, cmd.omega, cmd.t)

    def wait_for_agents(self) -> None:
        wanted = set(self.alive_keys)
        missing = self.agents.wait_for(wanted, self.wait_agents_s)
        if missing:
            names = sorted(self.alive_keys[k] for k in missing)
            self.log(f"starting without agents {names} (not alive after {self.wait_agents_s:g} s)")
            self.event("warning", f"agents not alive at start: {names}")

    def run_lockstep(self) -> None:
        steps = int(round(self.exp.duration_s / self.core.dt))
        timeout = self.exp.clock.tick_timeout_s
        for _ in range(steps + 1):
            if self.stop.is_set():
                break
            k = self.core.tick
            self.publish_tick()
            if k == steps:
                break
            pending = self.live_robots()
            answered: set[str] = set()
            end = time.monotonic() + timeout
            while pending - answered and not self.stop.is_set():
                left = end - time.monotonic()
                if left <= 0:
                    break
                try:
                    key, payload = self.inbox.get(timeout=min(left, 0.1))
                except queue.Empty:
                    pending = self.live_robots() | answered  # a dead agent is not waited for
                    continue
                got = self._decode(key, payload)
                if got is None:
                    continue
                rid, cmd = got
                if rid in answered and cmd.seq == k:
                    self.counts["cmd_duplicate"] += 1
                    continue
                if self._apply(rid, cmd, k):
                    answered.add(rid)
            missing = pending - answered
            self.counts["cmd_missing"] += len(missing)
            self.core.step()
            self._maybe_counts()

    def run_realtime(self) -> None:
        steps = int(round(self.exp.duration_s / self.core.dt))
        period = self.core.dt / self.exp.clock.time_scale
        start = time.monotonic()
        for k in range(steps + 1):
            if self.stop.is_set():
                break
            while True:
                try:
                    key, payload = self.inbox.get_nowait()
                except queue.Empty:
                    break
                got = self._decode(key, payload)
                if got is not None:
                    self._apply(got[0], got[1], None)
            self.publish_tick()
            if k == steps:
                break
            self.core.step()
            self._maybe_counts()
            # pace against the wall clock (not a synchronisation: the schedule itself)
            self.stop.wait(max(0.0, start + (k + 1) * period - time.monotonic()))

    def _maybe_counts(self) -> None:
        every = max(1, int(round(COUNT_EVERY_S / self.core.dt)))
        if self.core.tick % every == 0:
            self.event("counts", counts=self.all_counts())

    def run(self) -> dict[str, int]:
        self.event("started", f"{len(self.ids)} robots, {self.exp.clock.mode}")
        self.wait_for_agents()
        if self.exp.clock.mode == "lockstep":
            self.run_lockstep()
        else:
            self.run_realtime()
        counts = self.all_counts()
        self.event("finished" if not self.stop.is_set() else "stopped", counts=counts)
        return counts

    def close(self) -> None:
        self.token.undeclare()
        self.sub.undeclare()
        self.agents.close()
