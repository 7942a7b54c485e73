"""Live view of a run for the supervisor: latest truth of every robot, the ticks recorded,
tracker and agent counts, formation metrics and the stop-on-pass criterion.

Fed by the supervisor's observer (fleet.run.observer) with the true and fused poses and the
events; what the recording holds of the clock and the commands is the recorder process's to
say (fleet.run.ticks). Provenance is the key (docs/design.md, Trust): the run's lifecycle and
the tracker's counts are taken from tracker/events only, an agent's counts from its own
robot/<id>/events key only, and every payload is decoded with its model first; one that fails
is counted and ignored. Nothing here may raise into the observer.
"""

from __future__ import annotations

import math
import threading
from concurrent.futures import Future

import numpy as np

from fleet.analysis import metrics as M
from fleet.analysis.summary import SampleSeries, criterion_mask, series
from fleet.analysis.tolerances import Tolerances, exact, for_tracker
from fleet.config import Experiment
from fleet.errors import MessageError
from fleet.view.scan import scan_number
from fleet.wire import keys
from fleet.wire.messages import Event, Pose, Truth, View, decode, view_bytes


CHECK_EVERY_S = 0.2  # sim seconds between evaluations of the stop-on-pass criterion
# sim seconds between samples of the tracker's error (a statistic: the fused poses, 3.5 kB views
# at n = 50, decoded 5 times a second were a quarter of the supervisor's CPU, docs/benchmarks.md)
ERROR_EVERY_S = 1.0


class Progress:
    def __init__(self, exp: Experiment, run: str):
        self.exp = exp
        self.run = run
        self.ids = exp.robots.id_list()
        self.index = {rid: k for k, rid in enumerate(self.ids)}
        self._view_bytes = view_bytes(len(self.ids))
        self._lock = threading.Lock()
        self._rows: dict[float, dict[int, tuple[str, bytes]]] = {}  # truth (key, bytes) by tick, by robot
        self._parsed: dict[str, keys.Parsed | None] = {}  # keys parsed once per channel
        self.latest_t: float | None = None
        self.xy = self.theta = None
        self.tracker_counts: dict[str, int] = {}
        self.tracker_final: dict[str, int] | None = None  # counts of the tracker's last event
        self.agent_counts: dict[str, dict[str, int]] = {}
        self.world_faults: list[str] = []  # a live world's faults on tracker/events (a robot not ready, lost)
        self.malformed: dict[str, int] = {}  # per key: payloads that failed their model
        self._pose: dict[str, tuple[str, str, bytes]] = {}  # each robot's newest fused pose: key, topic, bytes
        # or, from the observer: t -> each robot's fused pose of that tick (else its newest), taken when judged
        self.estimates = None
        self._err_xy = self._err_th = 0.0
        self._err_n = 0
        self.sample_series = SampleSeries(exp)  # shared with the viewer: its frame of a judged tick asks again
        self._error_t: float | None = None  # sim time of the newest row the error was sampled on
        self.tracker_done = threading.Event()
        self.held_since: float | None = None
        self._checked_t: float | None = None
        # the strict tolerances follow from the configured tracker's fused error, measured on the
        # tracker's own core (~1 s): measured while the processes start, not in a callback
        self._tol: Future = Future()
        self.tolerance_error: str | None = None
        threading.Thread(target=self._tolerances, name="tolerances", daemon=True).start()

    def _tolerances(self) -> None:
        try:
            self._tol.set_result(for_tracker(self.exp))
        except Exception as exc:  # noqa: BLE001 - a bug; the paper's tolerances never pass a run too easily
            self.tolerance_error = f"{type(exc).__name__}: {exc}"
            self._tol.set_result(exact(self.exp))

    @property
    def tolerances(self) -> Tolerances:
        return self._tol.result()

    def parsed(self, key: str) -> keys.Parsed | None:
        """The key's parts if it is one of this run's (and of a robot it has), else None; once per key."""
        p = self._parsed.get(key, False)
        if p is False:
            p = keys.try_parse(key)
            if p is not None and (p.run != self.run or (p.kind == "robot" and p.robot not in self.index)):
                p = None  # not this run's, or a robot it does not have
            self._parsed[key] = p
        return p

    def on_message(self, key: str, payload: bytes, t: float | None = None) -> None:
        """Called by the observer thread for every sample it takes; never raises on a payload.
        Poses are kept as bytes and decoded when a complete row of truth is judged, at
        CHECK_EVERY_S of sim time: the supervisor decodes a few rows a second, not every tick.
        t: scan_number(payload), when the caller read it already (the observer, for the viewer too)."""
        p = self.parsed(key)
        if p is None:
            return
        try:
            if p.kind == "robot" and p.topic == "truth":
                self._on_truth(p.robot, key, payload, t)
            elif p.kind == "robot" and p.topic in ("pose", "view"):  # the fused pose, either transport
                with self._lock:
                    self._pose[p.robot] = (key, p.topic, payload)
            elif p.is_events:
                self._on_event(p, decode(Event, payload))
        except MessageError:
            self._bad(key)

    def _bad(self, key: str) -> None:
        with self._lock:
            self.malformed[key] = self.malformed.get(key, 0) + 1

    def _on_truth(self, rid: str, key: str, payload: bytes, t: float | None = None) -> None:
        t = scan_number(payload) if t is None else t
        if t is None:  # not in the wire's compact form: decode it now (a bad one is counted)
            t = decode(Truth, payload).t
        with self._lock:
            row = self._rows.setdefault(t, {})
            row[self.index[rid]] = (key, payload)
            if len(row) < len(self.ids):
                return
            for old in [s for s in self._rows if s <= t]:
                del self._rows[old]
            if (self._checked_t is not None and t - self._checked_t < CHECK_EVERY_S - 1e-9
                    and not self._stop_hold_open(t)):
                return  # judged at a fixed low rate of sim time, and on every tick of a hold a
                # stop on pass waits for (as the summary judges it: it must not skip the tick
                # that breaks it); a formation held for the rest of a run stays at the low rate
            self._checked_t = t
            poses = dict(self._pose)
        self._judge(t, row, poses)

    def _stop_hold_open(self, t: float) -> bool:
        """A stop-on-pass hold has begun and not yet lasted hold_s (under the lock)."""
        c = self.exp.criterion
        return c.stop_on_pass and self.held_since is not None and t - self.held_since < c.hold_s

    def _judge(self, t: float, row, poses) -> None:
        """Decode one complete row of truth (and the fused poses of the same tick), then
        update the picture, the tracker's error and the criterion."""
        sample_error = self._error_t is None or t - self._error_t >= ERROR_EVERY_S - 1e-9
        if not sample_error:
            poses = {}
        else:
            self._error_t = t
            if self.estimates is not None:
                poses = {**poses, **self.estimates(t)}
        truth = []
        for k in range(len(self.ids)):
            key, payload = row[k]
            try:
                m = decode(Truth, payload)
            except MessageError:
                self._bad(key)
                return
            truth.append(m)
        err = []
        for m, rid in zip(truth, self.ids):
            got = poses.get(rid)
            if got is None:
                continue
            key, topic, payload = got
            try:
                est = decode(Pose, payload) if topic == "pose" else decode(View, payload, self._view_bytes)
            except MessageError:
                self._bad(key)
                continue
            if est.t == m.t:  # the fused pose of the same tick: the tracker's error
                err.append(((est.x - m.x) ** 2 + (est.y - m.y) ** 2,
                            math.remainder(est.theta - m.theta, 2 * math.pi) ** 2))
        arr = np.array([(m.x, m.y, m.theta) for m in truth])
        with self._lock:
            for exy, eth in err:
                self._err_xy += exy
                self._err_th += eth
                self._err_n += 1
            self.latest_t, self.xy, self.theta = t, arr[:, :2], arr[:, 2]
            if self.criterion_holds():
                if self.held_since is None:
                    self.held_since = t
            else:
                self.held_since = None

    def tracking_error(self) -> dict:
        """RMS of fused pose minus ground truth over the judged ticks (what the robots saw)."""
        with self._lock:
            n = self._err_n
            if not n:
                return {"samples": 0}
            return {"samples": n, "rms_xy_m": math.sqrt(self._err_xy / n),
                    "rms_theta_deg": math.degrees(math.sqrt(self._err_th / n))}

    def _on_event(self, p: keys.Parsed, ev: Event) -> None:
        with self._lock:
            if p.kind == "tracker":
                if ev.kind == "fault" and ev.detail.startswith("world:") and ev.detail not in self.world_faults:
                    self.world_faults.append(ev.detail)  # the verdict's, also when nothing was recorded to judge
                if ev.counts:
                    self.tracker_counts = dict(ev.counts)
                if ev.kind in ("finished", "stopped"):
                    self.tracker_final = dict(ev.counts)
                    self.tracker_done.set()
            elif p.kind == "robot" and ev.counts:
                self.agent_counts[p.robot] = dict(ev.counts)

    def criterion_holds(self) -> bool:
        """The experiment's strict criterion at the newest sample (the same code as the summary)."""
        strict, _loose = criterion_mask(self.exp, self.sample_series(self.xy, self.theta), self.tolerances)
        return bool(strict is not None and strict[0])

    def passed_and_held(self) -> bool:
        with self._lock:
            return (self.held_since is not None and self.latest_t is not None
                    and self.latest_t - self.held_since >= self.exp.criterion.hold_s)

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
        if self.exp.criterion.radius is not None:  # a circle of the positions alone (a custom law)
            s = series(self.exp, xy[None], th[None])
            parts.append(f"radius={s['radius'][0]:5.2f} m spacing error={math.degrees(s['spacing_error'][0]):5.1f} deg")
        elif self.exp.law.circling:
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
