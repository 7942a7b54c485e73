"""What the supervisor watches of a run while it goes: the progress line and stop-on-pass
(fleet.run.progress) and the viewer channels (fleet.view.viewer), fed by a subscription of
its own to the true and fused poses and the events; never the positions, the commands or
the clock, which only the recorder process takes.

The zenoh callback only queues; one thread does the rest, so a slow viewer or live server
delays the picture, never the robots or the recording. A bug in either is counted
(errors), never raised into zenoh.
"""

from __future__ import annotations

import queue
import threading

import zenoh

from fleet.run.progress import Progress
from fleet.view.scan import scan_number
from fleet.view.viewer import Viewer
from fleet.wire import keys, transport

_STOP = object()
RING = 8  # fused poses zenoh keeps per robot until the observer takes them (ticks it may lag behind)


class Observer:
    def __init__(self, session: zenoh.Session, run: str, progress: Progress, viewer: Viewer | None):
        self.progress = progress
        self.viewer = viewer
        self.errors = 0
        self.max_backlog = 0
        self._q: queue.SimpleQueue = queue.SimpleQueue()
        self._t = 0.0  # the newest sim time seen: where an event without one is drawn
        # the fused poses (views at n = 50: 3.5 kB each, half the messages of a tick) are wanted
        # only when a row is judged or a frame drawn: each robot's newest RING stay in zenoh
        # (Rust), taken from there then, never handed to Python one by one (docs/benchmarks.md)
        self._topic = "view" if progress.exp.transport() == "view" else "pose"
        key_of = keys.view if self._topic == "view" else keys.pose
        self._rings = {rid: (key_of(run, rid), session.declare_subscriber(key_of(run, rid),
                                                                           zenoh.handlers.RingChannel(RING)))
                       for rid in progress.ids}
        self._held: dict[str, dict[float, bytes]] = {rid: {} for rid in progress.ids}  # t -> payload, newest RING
        self._ring_lock = threading.Lock()
        progress.estimates = self.estimates
        if viewer is not None:
            viewer.estimates = self.estimates
        self._thread = threading.Thread(target=self._drain, name="observer", daemon=True)
        self._thread.start()
        wanted = [keys.all_robots(run, topic) for topic in ("truth", "events")]
        wanted += [keys.tracker_events(run), keys.supervisor_events(run)]
        self._session = session
        self._declared = transport.declare_keys(session, [  # their samples take cached routes
            k for rid in progress.ids for k in (keys.truth(run, rid), keys.robot_events(run, rid))])
        self.subs = [session.declare_subscriber(k, self._on_sample) for k in wanted]

    def estimates(self, t: float | None = None) -> dict[str, tuple[str, str, bytes]]:
        """Each robot's fused pose (key, topic, payload): the one of sim time t if zenoh still
        holds it, else the newest; robots with none yet are left out."""
        out = {}
        with self._ring_lock:
            for rid, (key, sub) in self._rings.items():
                held = self._held[rid]
                while (s := sub.try_recv()) is not None:
                    payload = s.payload.to_bytes()
                    at = scan_number(payload)
                    held[at if at is not None else -1.0] = payload
                while len(held) > RING:
                    del held[next(iter(held))]
                if held:
                    got = held.get(t) if t is not None else None
                    out[rid] = (key, self._topic, got if got is not None else held[next(reversed(held))])
        return out

    def _on_sample(self, sample: zenoh.Sample) -> None:
        self._q.put((str(sample.key_expr), sample.payload.to_bytes()))

    def _drain(self) -> None:
        while True:
            item = self._q.get()
            if item is _STOP:
                return
            backlog = self._q.qsize()
            if backlog > self.max_backlog:
                self.max_backlog = backlog
            key, payload = item
            try:
                t = scan_number(payload)  # read once, for both
                self.progress.on_message(key, payload, t)
                if self.viewer is not None:
                    self._view(key, payload, t)
            except Exception:  # noqa: BLE001 - the picture must never stop the run
                self.errors += 1

    def _view(self, key: str, payload: bytes, t: float | None) -> None:
        p = self.progress.parsed(key)  # the key parsed once, for both
        if p is None or not (p.is_events or p.topic in ("truth", "pose", "view")):
            return
        kind = "events" if p.is_events else "truth" if p.topic == "truth" else "pose"
        name = p.robot if p.kind == "robot" else p.kind
        # on the recording's timeline, as its writer places a sample: at its own t, or (none,
        # or out of the run) at the newest tick's
        if t is None or not 0.0 <= t <= self.progress.exp.duration_s + 1.0:
            t = self._t
        elif kind == "truth" and t > self._t:
            self._t = t
        ns = self.viewer.start_ns + round(t * 1e9)
        if kind == "truth":
            self.viewer.on_truth(name, payload, ns)
        elif kind == "pose":
            self.viewer.on_estimate(name, payload)
        else:
            self.viewer.on_event(name, payload, ns)

    def close(self) -> None:
        """Stop taking samples, finish what is queued, and draw the last frame."""
        for s in self.subs:
            s.undeclare()
        transport.undeclare_keys(self._session, self._declared)
        self._q.put(_STOP)
        self._thread.join()
        try:
            if self.viewer is not None:
                try:
                    self.viewer.emit()
                except Exception:  # noqa: BLE001
                    self.errors += 1
        finally:
            with self._ring_lock:
                for _key, sub in self._rings.values():
                    sub.undeclare()
                self._rings = {}
