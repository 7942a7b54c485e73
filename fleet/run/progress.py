"""Live view of a run for the supervisor: latest truth of every robot, the ticks recorded,
tracker and agent counts, formation metrics and the stop-on-pass criterion.

Fed by the recorder thread with every recorded sample. Provenance is the key (docs/design.md,
Trust): the run's lifecycle and the tracker's counts are taken from tracker/events only, an
agent's counts from its own robot/<id>/events key only, and every payload is decoded with its
model first; one that fails is counted and ignored. Nothing here may raise into the recorder.
"""

from __future__ import annotations

import math
import threading

import numpy as np

from fleet.analysis import metrics as M
from fleet.analysis.summary import criterion_mask, series
from fleet.config import Experiment
from fleet.errors import KeyError_, MessageError
from fleet.wire import keys
from fleet.wire.messages import Clock, Cmd, Event, Pose, Truth, View, decode, view_bytes


CHECK_EVERY_S = 0.2  # sim seconds between evaluations of the stop-on-pass criterion


class Progress:
    def __init__(self, exp: Experiment, run: str):
        self.exp = exp
        self.run = run
        self.ids = exp.robots.id_list()
        self.index = {rid: k for k, rid in enumerate(self.ids)}
        self._view_bytes = view_bytes(len(self.ids))
        self._lock = threading.Lock()
        self._ticks_cv = threading.Condition(self._lock)  # a tick's clock was recorded
        self._rows: dict[float, dict[int, tuple[float, float, float]]] = {}
        self._parsed: dict[str, keys.Parsed | None] = {}  # keys parsed once per channel
        self.latest_t: float | None = None
        self.xy = self.theta = None
        self.tracker_counts: dict[str, int] = {}
        self.tracker_final: dict[str, int] | None = None  # counts of the tracker's last event
        self.agent_counts: dict[str, dict[str, int]] = {}
        # the ticks whose clock is recorded, one bit a tick (an hour at 20 Hz is 9 kB; a set of
        # ints grew the supervisor by 10 MB an hour, docs/benchmarks.md); seqs off the run's
        # clock are not ticks of it
        self._last_seq = int(round(exp.duration_s * exp.tracker.pose_hz)) + 1
        self._ticks = bytearray((self._last_seq >> 3) + 1)
        self._n_ticks = 0
        self.malformed: dict[str, int] = {}  # per key: payloads that failed their model
        self._last_cmd_t: dict[str, float] = {}
        self.answered: dict[str, int] = {}  # the newest tick each robot's recorded commands answer
        self._clock_t = float("-inf")  # sim time of the newest tick recorded
        self._pose: dict[str, tuple[float, float, float, float]] = {}
        self._err_xy = self._err_th = 0.0
        self._err_n = 0
        self.cmd_gap_s: dict[str, float] = {}
        self.tracker_done = threading.Event()
        self.held_since: float | None = None
        self._checked_t: float | None = None

    def _parse(self, key: str) -> keys.Parsed | None:
        p = self._parsed.get(key, False)
        if p is False:
            try:
                p = keys.parse(key)
            except KeyError_:
                p = None
            if p is not None and (p.run != self.run or (p.kind == "robot" and p.robot not in self.index)):
                p = None  # not this run's, or a robot it does not have
            self._parsed[key] = p
        return p

    def on_message(self, key: str, payload: bytes) -> None:
        """Called by the recorder thread for every recorded sample; never raises on a payload."""
        p = self._parse(key)
        if p is None:
            return
        try:
            if p.kind == "robot" and p.topic == "truth":
                self._on_truth(p.robot, decode(Truth, payload))
            elif p.kind == "robot" and p.topic in ("pose", "view"):  # the fused pose, either transport
                m = decode(Pose, payload) if p.topic == "pose" else decode(View, payload, self._view_bytes)
                with self._lock:
                    self._pose[p.robot] = (m.t, m.x, m.y, m.theta)
            elif p.kind == "robot" and p.topic == "cmd":
                c = decode(Cmd, payload)
                self._on_cmd(p.robot, c.t)
                with self._lock:
                    if c.seq > self.answered.get(p.robot, -1):
                        self.answered[p.robot] = c.seq
                        self._ticks_cv.notify_all()
            elif p.kind == "clock":
                clock = decode(Clock, payload)
                seq, decoded_t = clock.seq, clock.t
                with self._lock:
                    if 0 <= seq <= self._last_seq and not self._ticks[seq >> 3] & (1 << (seq & 7)):
                        self._ticks[seq >> 3] |= 1 << (seq & 7)
                        self._n_ticks += 1
                    self._clock_t = max(self._clock_t, decoded_t)
                    self._ticks_cv.notify_all()
            elif p.is_events:
                self._on_event(p, decode(Event, payload))
        except MessageError:
            with self._lock:
                self.malformed[key] = self.malformed.get(key, 0) + 1

    def _on_truth(self, rid: str, m: Truth) -> None:
        k = self.index[rid]
        with self._lock:
            est = self._pose.get(rid)
            if est is not None and est[0] == m.t:  # the fused pose of the same tick: the tracker's error
                self._err_xy += (est[1] - m.x) ** 2 + (est[2] - m.y) ** 2
                self._err_th += math.remainder(est[3] - m.theta, 2 * math.pi) ** 2
                self._err_n += 1
            row = self._rows.setdefault(m.t, {})
            row[k] = (m.x, m.y, m.theta)
            if len(row) == len(self.ids):
                self._complete(m.t, row)

    def _on_cmd(self, rid: str, t: float) -> None:
        """The longest stretch of sim time without a command from each robot (a link gap), by
        the time a command reached the recording (its tick, or the newest tick recorded when it
        came later): a backlog answered in a burst after a stall is no answer in its time."""
        with self._lock:
            t = max(t, self._clock_t)
            last = self._last_cmd_t.get(rid)
            if last is not None and t > last:
                self.cmd_gap_s[rid] = max(self.cmd_gap_s.get(rid, 0.0), t - last)
            if last is None or t > last:
                self._last_cmd_t[rid] = t

    def tracking_error(self) -> dict:
        """RMS of fused pose minus ground truth over every recorded tick (what the robots saw)."""
        with self._lock:
            n = self._err_n
            if not n:
                return {"samples": 0}
            return {"samples": n, "rms_xy_m": math.sqrt(self._err_xy / n),
                    "rms_theta_deg": math.degrees(math.sqrt(self._err_th / n))}

    def gaps(self, longer_than_s: float) -> dict[str, float]:
        with self._lock:
            return {r: round(g, 3) for r, g in sorted(self.cmd_gap_s.items()) if g > longer_than_s}

    def _on_event(self, p: keys.Parsed, ev: Event) -> None:
        with self._lock:
            if p.kind == "tracker":
                if ev.counts:
                    self.tracker_counts = dict(ev.counts)
                if ev.kind in ("finished", "stopped"):
                    self.tracker_final = dict(ev.counts)
                    self.tracker_done.set()
            elif p.kind == "robot" and ev.counts:
                self.agent_counts[p.robot] = dict(ev.counts)

    def _complete(self, t: float, row) -> None:
        for old in [s for s in self._rows if s <= t]:
            del self._rows[old]
        arr = np.array([row[k] for k in range(len(self.ids))])
        self.latest_t, self.xy, self.theta = t, arr[:, :2], arr[:, 2]
        if self._checked_t is not None and t - self._checked_t < CHECK_EVERY_S:
            return  # the criterion at a fixed low rate of sim time, not on every tick
        self._checked_t = t
        if self.criterion_holds():
            if self.held_since is None:
                self.held_since = t
        else:
            self.held_since = None

    def criterion_holds(self) -> bool:
        """The experiment's strict criterion at the newest sample (the same code as the summary)."""
        strict, _loose = criterion_mask(self.exp, series(self.exp, self.xy[None], self.theta[None]))
        return bool(strict is not None and strict[0])

    def passed_and_held(self) -> bool:
        with self._lock:
            return (self.held_since is not None and self.latest_t is not None
                    and self.latest_t - self.held_since >= self.exp.criterion.hold_s)

    def recorded(self) -> int:
        with self._lock:
            return self._n_ticks

    def wait_recorded(self, ticks: int, timeout_s: float) -> bool:
        """Block until the clocks of ticks 0 .. ticks-1 are recorded, or the deadline passes:
        at the end of a run the last ticks may still be on their way to the recorder."""
        with self._ticks_cv:
            return self._ticks_cv.wait_for(lambda: self._n_ticks >= ticks, timeout_s)

    def wait_answered(self, seq: int, robots, timeout_s: float) -> bool:
        """Block until a command of each of robots answering tick seq (or later) is recorded, or
        the deadline passes: the answers to a run's last tick are on their way as it ends."""
        with self._ticks_cv:
            return self._ticks_cv.wait_for(lambda: all(self.answered.get(r, -1) >= seq for r in robots), timeout_s)

    def missing_ticks(self, ticks: int) -> list[tuple[int, int]]:
        """The ticks below `ticks` whose clock is not recorded, as (first, last) ranges."""
        with self._lock:
            gone = [k for k in range(ticks) if k > self._last_seq or not self._ticks[k >> 3] & (1 << (k & 7))]
        out: list[tuple[int, int]] = []
        for k in gone:
            if out and out[-1][1] == k - 1:
                out[-1] = (out[-1][0], k)
            else:
                out.append((k, k))
        return out

    def line(self, alive: int, wall_s: float | None = None, width: int | None = None) -> str:
        """One status line: sim time, wall time, speed, ETA, formation, criterion held, links.
        Parts are dropped from the end to fit width (a terminal's columns)."""
        with self._lock:
            if self.latest_t is None:
                return f"waiting for the first tick ... robots alive {alive}/{len(self.ids)}"[:width]
            t, xy, th = self.latest_t, self.xy, self.theta
            counts = dict(self.tracker_counts)
            held = None if self.held_since is None else t - self.held_since
        dur = self.exp.duration_s
        parts = [f"t={t:6.1f}/{dur:g} s"]
        if wall_s:
            speed = t / wall_s
            parts.append(f"wall {wall_s:5.1f} s x{speed:4.1f}")
            if speed > 0:
                parts.append(f"ETA {max(0.0, dur - t) / speed:4.0f} s")
        parts.append(f"|p|={M.order_parameter(th):.3f}")
        if self.exp.law.name.startswith("circular"):
            s = series(self.exp, xy[None], th[None])
            parts.append(f"centre spread={s['centre_spread'][0] * 100:5.1f} cm")
        if self.exp.criterion_kind() != "none":
            parts.append(f"held {held:4.1f}/{self.exp.criterion.hold_s:g} s" if held is not None else "not held")
        parts.append(f"min dist={M.min_distance(xy):.2f} m")
        if self.exp.robots.radius > 0:
            parts.append(f"contacts {counts.get('contacts', 0)}")
        parts.append(f"alive {alive}/{len(self.ids)}")
        parts.append(f"missed {counts.get('cmd_missing', 0)}")
        out = parts[0]
        for part in parts[1:]:
            if width is not None and len(out) + 2 + len(part) > width:
                break
            out += "  " + part
        return out
