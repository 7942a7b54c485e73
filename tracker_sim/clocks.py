"""The tracker's clocks and the commands they take (a mixin of tracker_sim.node.TrackerNode).

lockstep: publish tick k, wait until every live agent (liveliness token) has answered tick k
or tick_timeout_s passes (late/missing counted), then step. The callback that brings the
tick's last answer wakes the main thread (once a tick); the lock guards the core against the
callbacks while the main thread publishes and steps. It never steps while it has no router:
if the link went away during a tick, it waits for the reconnect, for the agents and the
recorder to be back, and publishes the same tick again (counted as a replay). A robot whose
token goes away mid-tick (its relay router restarting) is waited for the same way, up to
clock.rejoin_s, before the run steps without it.
realtime: step against the wall clock times time_scale, applying the newest command of each
robot (drained from the inbox once a tick).

One clock per run, the tracker's (docs/design.md, Trust): a command must answer the current tick
(lockstep) or a tick within the last stale_s (realtime); one from the future is rejected and
counted; the watchdog ages a command by the tracker's own time of receipt.
"""

from __future__ import annotations

import queue
import time

import zenoh

from fleet.errors import BadKeyError, MessageError
from fleet.wire import keys
from fleet.wire.messages import Cmd, Event, decode

WARN_FIRST = 10  # malformed commands reported one by one; the rest are counted
REPLAY_EVERY_S = 0.1  # lockstep: how often a tick is published again for robots just back


class Clocks:
    # -- callbacks: short, and never silent when they fail
    def _on_cmd(self, sample: zenoh.Sample) -> None:
        try:
            item = (str(sample.key_expr), sample.payload.to_bytes())
            if self.exp.clock.mode == "realtime":
                self.inbox.put(item)
                return
            with self.lock:
                self._take(*item)
        except Exception as exc:  # noqa: BLE001 - counted and said, and the tracker goes on
            self.counts["callback_errors"] += 1
            if self.counts["callback_errors"] <= WARN_FIRST:
                self.log(f"command callback failed: {type(exc).__name__}: {exc}")

    def _on_supervisor(self, sample: zenoh.Sample) -> None:
        """The supervisor's 'stop' ends the run as SIGINT would (the only way to reach a tracker
        on another host); anything else on its key, or a payload that does not decode, is let be."""
        try:
            event = decode(Event, sample.payload.to_bytes())
        except MessageError:  # not a stop: counted, and the run goes on
            self.counts["supervisor_malformed"] += 1
            return
        if event.kind == "stop":
            self.stop.set()

    def _take(self, key: str, payload: bytes) -> None:
        """lockstep (under the lock): a command for the tick being collected is applied, one
        for any other tick is counted late (or from the future); the last one closes the tick."""
        got = self._decode(key, payload)
        if got is None:
            return
        rid, cmd = got
        if self.collecting is None:  # between ticks: it answers no tick that is open
            self._apply(rid, cmd, self.core.tick, count_only=True)
            return
        k, answered, pending = self.collecting
        if rid in answered and cmd.seq == k:
            self.counts["cmd_duplicate"] += 1
        elif self._apply(rid, cmd, k):
            answered.add(rid)
            if pending <= answered:
                self.tick_done.set()

    def _decode(self, key: str, payload: bytes):
        """(rid, Cmd) or None; malformed and foreign commands are counted and dropped."""
        rid = self._cmd_keys.get(key)
        if rid is None:
            try:
                p = keys.parse(key)
            except BadKeyError:
                p = None
            if p is None or p.robot not in self.core.index or p.run != self.run_id:
                self.counts["cmd_foreign"] += 1
                return None
            rid = self._cmd_keys[key] = p.robot  # only the run's own robots' keys are kept: n at most
        try:
            return rid, decode(Cmd, payload)
        except MessageError as exc:
            self.counts["cmd_malformed"] += 1
            if self.counts["cmd_malformed"] <= WARN_FIRST:  # then only in the periodic counts
                self.event("warning", f"dropped cmd from {rid}: {exc}")
            return None


    def live_robots(self) -> frozenset[str]:
        """The run's robots whose liveliness token is up; built again only when a token came or
        went (it is asked several times a tick: 6 % of the tracker's Python time at n = 50)."""
        version = self.agents.version  # read before the snapshot: a change in between rebuilds it next time
        if version != self._live_version:
            self._live = frozenset(self.alive_keys[k] for k in self.agents.snapshot() if k in self.alive_keys)
            self._live_version = version
        return self._live

    def _apply(self, rid: str, cmd: Cmd, tick: int | None, count_only: bool = False) -> bool:
        """Apply a command if it answers the tracker's clock; True if it did.

        lockstep (tick given): it must answer exactly the current tick (seq and t). realtime:
        its tick must not be in the future, nor older than stale_s (a stop is always taken).
        count_only: lockstep between ticks, nothing is applied, a late answer is counted."""
        c = self.core
        if cmd.seq > c.tick or cmd.t > c.t + 1e-9:
            self.counts["cmd_future"] += 1
            return False
        if tick is not None:
            if count_only or cmd.seq != tick or abs(cmd.t - c.t) > 1e-9:
                self.counts["cmd_late"] += 1
                return False
        elif cmd.t < c.t - self.exp.agent.stale_s and not (cmd.v == 0.0 and cmd.omega == 0.0):
            self.counts["cmd_stale"] += 1
            return False
        return c.set_command(rid, cmd.v, cmd.omega, c.t)  # aged from its receipt, by our clock

    # -- the link to the router (lockstep must not step without it)
    def recorder_matched(self) -> bool:
        """The recorder subscribes to the clock; nothing else of a run does (the supervisor's
        observer takes the truth too, so a truth publisher matched by it alone said the
        recorder was back while it was not, and the ticks in between were lost to the file)."""
        return self.clock_pub.matching_status.matching

    def link(self) -> tuple[str, ...]:
        """The routers this Zenoh session is connected to now (empty while the link is down)."""
        return tuple(str(z) for z in self.s.info.routers_zid())

    def wait_link(self, expect_agents: set[str], recorder_seen: bool) -> tuple[str, ...]:
        """Block (stop-aware) until a router is back; then give the agents that were alive and
        the recorder up to wait_agents_s to re-declare. Returns the new link."""
        announced = False
        while not self.link() and not self.stop.is_set():
            if not announced:
                self.counts["link_lost"] += 1
                self.log(f"lost the router at tick {self.core.tick}: waiting (not stepping)")
                announced = True
            self.stop.wait(0.05)  # polling the session's link state: zenoh has no event for it
        end = time.monotonic() + self.wait_agents_s
        wanted = {k for k, rid in self.alive_keys.items() if rid in expect_agents}
        self.agents.wait_for(wanted, max(0.0, end - time.monotonic()))
        while recorder_seen and not self.recorder_matched() and not self.stop.is_set():
            if time.monotonic() > end:
                self.log("the recorder did not come back after the reconnect")
                break
            self.stop.wait(0.02)
        if announced:
            self.event("warning", f"router link back at tick {self.core.tick}; replaying the tick")
        return self.link()

    def wait_for_agents(self) -> None:
        wanted = set(self.alive_keys)
        missing = self.agents.wait_for(wanted, self.wait_agents_s)
        if missing:
            names = sorted(self.alive_keys[k] for k in missing)
            self.log(f"starting without agents {names} (not alive after {self.wait_agents_s:g} s)")
            self.event("warning", f"agents not alive at start: {names}")
        self.started_with = {self.alive_keys[k] for k in wanted - missing}

    def run_lockstep(self) -> None:
        steps = int(round(self.exp.duration_s / self.core.dt))
        timeout = self.exp.clock.tick_timeout_s
        link = self.link()
        for _ in range(steps + 1):
            if self.stop.is_set():
                break
            k = self.core.tick
            answered: set[str] = set()
            expected = self.live_robots()
            replay = False
            rejoin_end = None  # robots back from a disappearance: replay until they answer, or this
            while not self.stop.is_set():
                recorder_seen = self.recorder_matched()
                if not self.link():
                    link = self.wait_link(expected, recorder_seen)
                with self.lock:  # open tick k before its first message leaves: answers may come at once
                    self.collecting = (k, answered, self.live_robots() | answered)
                    self.tick_done.clear()
                    self.publish_tick(replay)
                if k == steps:
                    break
                wait = timeout if rejoin_end is None else min(REPLAY_EVERY_S, max(0.0, rejoin_end - time.monotonic()))
                missing = self._collect(answered, wait)
                replay = True
                if self.link() != link:
                    # the router went away (or was replaced) during this tick: what we sent may
                    # be lost; do not step on it
                    link = self.wait_link(expected | answered, recorder_seen)
                elif rejoin_end is not None and missing and time.monotonic() < rejoin_end:
                    continue  # a robot's token can be back before its subscription: publish again
                elif self._rejoined(k, answered):
                    # a robot back may need seconds more for its subscription on a loaded host:
                    # it is alive, so it gets rejoin_s to answer, not only a tick's timeout
                    rejoin_end = time.monotonic() + max(timeout, self.exp.clock.rejoin_s)
                else:
                    break
            with self.lock:
                self.collecting = None
                if k == steps or self.stop.is_set():
                    break
                # every robot alive at the start without a valid answer, whatever the reason (dead,
                # cut off, late): not only those whose token is still up
                self.counts["cmd_missing"] += len(missing | (self.started_with - answered))
                self.core.step()
                self.tell_contacts()
                self._maybe_counts()

    def _rejoined(self, k: int, answered: set[str]) -> bool:
        """lockstep: robots the run started with whose token went away during tick k without
        answering it (a relay router restarting, a flapping link: the agent may well be alive)
        get clock.rejoin_s to come back before the run steps without them. True if any came
        back: the tick is then published again, for them. One wait per disappearance: one that
        does not come back in time is stepped without (counted missing) until it does."""
        live = self.live_robots()
        self.given_up &= self.started_with - live  # back since: a later disappearance waits again
        gone = self.started_with - live - answered - self.given_up
        if not gone:
            return False
        wait_s = self.exp.clock.rejoin_s
        self.log(f"tick {k}: {sorted(gone)} went away; waiting up to {wait_s:g} s for them to come back")
        wanted = {key for key, rid in self.alive_keys.items() if rid in gone}
        end = time.monotonic() + wait_s
        missing = wanted
        while missing and not self.stop.is_set() and self.link():
            left = end - time.monotonic()
            if left <= 0:
                break
            missing = self.agents.wait_for(wanted, min(left, 0.1))  # polls stop and the link too
        back = gone - {self.alive_keys[key] for key in missing}
        self.given_up |= gone - back
        if back:
            self.event("warning", f"{sorted(back)} back at tick {k}; replaying the tick")
        if gone - back:
            self.log(f"stepping without {sorted(gone - back)} (not back after {wait_s:g} s)")
        return bool(back)

    def _collect(self, answered: set[str], timeout: float) -> set[str]:
        """Wait until the callbacks have every live agent's answer to the open tick (they add to
        answered, and the last one sets tick_done), the timeout passes or the link goes; the
        missing ones. A dead agent's token going away shrinks what is waited for."""
        end = time.monotonic() + timeout
        while not self.stop.is_set():
            with self.lock:
                k, _, _ = self.collecting
                pending = self.live_robots() | answered
                self.collecting = (k, answered, pending)
                if pending <= answered:
                    return set()
            left = end - time.monotonic()
            if left <= 0 or not self.link():
                break
            self.tick_done.wait(min(left, 0.1))
        with self.lock:
            return (self.live_robots() | answered) - answered

    def run_realtime(self) -> None:
        """Step on the wall clock's schedule; count, per tick, the live robots whose answer to
        the previous tick had not arrived (missing), answers that came later than that (late),
        and ticks whose work overran the next tick's start."""
        steps = int(round(self.exp.duration_s / self.core.dt))
        period = self.core.dt / self.exp.clock.time_scale
        start = time.monotonic()
        for k in range(steps + 1):
            if self.stop.is_set() or (self.world.live and self.world.ended):
                break
            while True:
                try:
                    key, payload = self.inbox.get_nowait()
                except queue.Empty:
                    break
                self._take_realtime(key, payload)
            if k > 0:
                self.counts["cmd_missing"] += sum(self.answered.get(r, -1) < k - 1
                                                  for r in self.started_with | self.live_robots())
            self.publish_tick()
            if k == steps:
                break
            self.core.step()
            if self.world.live:
                self.sent_commands()
            self.tell_contacts()
            self._maybe_counts()
            # pace against the wall clock (not a synchronisation: the schedule itself)
            left = start + (k + 1) * period - time.monotonic()
            if left < 0:
                self.counts["ticks_overrun"] += 1
                lag_ms = int(-left * 1000)
                if lag_ms > self.counts["lag_ms_max"]:
                    bound_ms = self.exp.clock.max_lag_s * 1000
                    if self.counts["lag_ms_max"] <= bound_ms < lag_ms:  # say it once, when it happens
                        self.event("fault", f"realtime: {-left:.2f} s behind the wall clock at t = "
                                            f"{self.core.t:.2f} s (clock.max_lag_s {self.exp.clock.max_lag_s:g} s)")
                    self.counts["lag_ms_max"] = lag_ms
            if self.world.live:
                self._commands_until(start + (k + 1) * period)
            else:
                self.stop.wait(max(0.0, left))

    def _take_realtime(self, key: str, payload: bytes) -> str | None:
        """realtime: apply one command if it answers the clock; the robot's id if it did."""
        got = self._decode(key, payload)
        if got is None:
            return None
        rid, cmd = got
        if cmd.seq < self.core.tick - 1:
            self.counts["cmd_late"] += 1
        if not self._apply(rid, cmd, None):
            return None
        self.answered[rid] = max(self.answered.get(rid, -1), cmd.seq)
        if self.world.live:
            self.answered_tick(rid, cmd.seq)
        return rid

    def _commands_until(self, deadline: float) -> None:
        """A live world between ticks: each command goes to its robot's base as it arrives,
        not at the next tick (that tick sends it again, with the others)."""
        while not self.stop.is_set():
            left = deadline - time.monotonic()
            if left <= 0:
                return
            try:  # the stop is looked at every 50 ms: a SimpleQueue has no way to be woken by it
                key, payload = self.inbox.get(timeout=min(left, 0.05))
            except queue.Empty:
                continue
            rid = self._take_realtime(key, payload)
            if rid is not None:
                self.core.send_now(rid)
                self.sent_commands()
