"""Live view of a run for the supervisor: latest truth of every robot, tracker counts,
formation metrics and the stop-on-pass criterion (pure apart from json decoding)."""

from __future__ import annotations

import json
import math
import threading

import numpy as np

from fleet.wire import keys
from fleet.analysis import metrics as M
from fleet.config import Experiment
from fleet.errors import KeyError_


class Progress:
    def __init__(self, exp: Experiment, run: str):
        self.exp = exp
        self.ids = exp.robots.id_list()
        self.index = {rid: k for k, rid in enumerate(self.ids)}
        self._lock = threading.Lock()
        self._rows: dict[float, dict[int, tuple[float, float, float]]] = {}
        self.latest_t: float | None = None
        self.xy = self.theta = None
        self.tracker_counts: dict[str, int] = {}
        self.agent_counts: dict[str, dict[str, int]] = {}
        self.tracker_done = threading.Event()
        self.held_since: float | None = None

    def on_message(self, key: str, payload: bytes) -> None:
        """Called by the recorder thread for every recorded sample."""
        try:
            p = keys.parse(key)
        except KeyError_:
            return
        if p.kind == "robot" and p.topic == "truth":
            k = self.index.get(p.robot)
            if k is None:
                return
            m = json.loads(payload)
            with self._lock:
                row = self._rows.setdefault(m["t"], {})
                row[k] = (m["x"], m["y"], m["theta"])
                if len(row) == len(self.ids):
                    self._complete(m["t"], row)
        elif p.kind == "events":
            ev = json.loads(payload)
            with self._lock:
                if ev.get("source") == "tracker":
                    if ev.get("counts"):
                        self.tracker_counts = ev["counts"]
                    if ev.get("kind") in ("finished", "stopped"):
                        self.tracker_done.set()
                elif str(ev.get("source", "")).startswith("agent/") and ev.get("counts"):
                    self.agent_counts[ev["source"][6:]] = ev["counts"]

    def _complete(self, t: float, row) -> None:
        for old in [s for s in self._rows if s <= t]:
            del self._rows[old]
        arr = np.array([row[k] for k in range(len(self.ids))])
        self.latest_t, self.xy, self.theta = t, arr[:, :2], arr[:, 2]
        if self.criterion_holds():
            if self.held_since is None:
                self.held_since = t
        else:
            self.held_since = None

    def criterion_holds(self) -> bool:
        kind = self.exp.criterion_kind()
        c = self.exp.criterion
        if kind == "circle":
            fit = M.circle_fit(self.xy, self.theta, self.exp.robots.speed, self.exp.law.omega0)
            return M.circle_ok(fit, c.center_tol, c.radius_tol, math.radians(c.spacing_tol_deg))
        if kind == "parallel":
            return M.heading_spread(self.theta) <= math.radians(c.heading_tol_deg)
        return False

    def passed_and_held(self) -> bool:
        with self._lock:
            return (self.held_since is not None and self.latest_t is not None
                    and self.latest_t - self.held_since >= self.exp.criterion.hold_s)

    def line(self, alive: int) -> str:
        with self._lock:
            if self.latest_t is None:
                return f"waiting for the first tick ... robots alive {alive}/{len(self.ids)}"
            t, xy, th = self.latest_t, self.xy, self.theta
            counts = dict(self.tracker_counts)
        parts = [f"t={t:6.1f}/{self.exp.duration_s:g} s", f"R={M.order_parameter(th):.3f}",
                 f"|p|={M.order_parameter(th):.3f}"]
        if self.exp.law.name.startswith("circular"):
            fit = M.circle_fit(xy, th, self.exp.robots.speed, self.exp.law.omega0)
            parts.append(f"centre spread={fit.spread * 100:5.1f} cm")
        parts.append(f"min dist={M.min_distance(xy):.2f} m")
        parts.append(f"alive {alive}/{len(self.ids)}")
        parts.append(f"missed {counts.get('cmd_missing', 0)}")
        return "  ".join(parts)
