"""Visual measurements of each neighbour from timestamped fused positions (pure).

Inputs are the robot's own fused pose and its neighbours' fused positions, each stamped with
the tracker tick time; samples are matched by stamp, never by arrival, so duplicated, late and
out-of-order samples change nothing. Per track, a least-squares line over the last
``window_s`` seconds (a quadratic in t from four samples on, a line below that) gives position
and velocity at the evaluation time. The quadratic's velocity is exact for constant
acceleration, so it has no lag on the arcs the robots drive (a line fit would lag window_s/2);
its noise falls as window^-1.5, so a noisy tracker wants a longer window (0.5 s default).
From those, with the definitions of fleet.control.measurements:

    r = p_j - p_i, l = |r|, beta = atan2(r) - theta_i,
    flow = (r x r') / l^2 - omega_i   (includes the robot's own rotation),
    loom = (r . r') / l^2.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np


MAX_SAMPLES = 256  # a track's samples when the estimator is not told its rate
TWO_PI = 2.0 * math.pi


def samples_for(window_s: float, stale_s: float, pose_hz: float) -> int:
    """How many samples a track must keep at pose_hz: a fit's window back from a tick that is
    at most stale_s older than the newest sample, and a second more. Not more: every tick
    drops a track's oldest sample, and a longer list is memory a tick touches for nothing."""
    return math.ceil((window_s + stale_s + 1.0) * pose_hz) + 8


@dataclass
class Track:
    """Stamped 2-D samples of one body, kept sorted by time, one per stamp, at most ``keep``."""

    t: list[float] = field(default_factory=list)
    xy: list[tuple[float, float]] = field(default_factory=list)
    keep: int = MAX_SAMPLES

    def add(self, t: float, x: float, y: float) -> bool:
        """Insert a sample; False (ignored) if that stamp is already held or it is non-finite."""
        if not (math.isfinite(t) and math.isfinite(x) and math.isfinite(y)):
            return False
        return self.add_finite(t, x, y)

    def add_finite(self, t: float, x: float, y: float) -> bool:
        """add() of a sample known finite (a decoded View's: its model refuses NaN and infinity)."""
        ts = self.t
        if not ts or t > ts[-1]:  # the usual case, the newest stamp: appended, no search
            ts.append(t)
            self.xy.append((x, y))
            if len(ts) > self.keep:
                del ts[0], self.xy[0]
            return True
        k = bisect.bisect_left(self.t, t)
        if k < len(self.t) and self.t[k] == t:
            return False
        self.t.insert(k, t)
        self.xy.insert(k, (x, y))
        if len(self.t) > self.keep:
            del self.t[0], self.xy[0]
        return True

    def newest(self) -> float:
        return self.t[-1] if self.t else -math.inf

    def at(self, t: float):
        """The sample stamped exactly t, or None."""
        ts = self.t
        if ts and ts[-1] == t:  # the usual case: the tick being answered is the newest
            return self.xy[-1]
        k = bisect.bisect_left(ts, t)
        if k < len(self.t) and self.t[k] == t:
            return self.xy[k]
        return None

    def fit(self, t_eval: float, window_s: float):
        """(position, velocity) at t_eval from the samples in [t_eval - window_s, t_eval].

        velocity is None with fewer than two samples. Returns None when no sample is in the
        window.
        """
        lo = bisect.bisect_left(self.t, t_eval - window_s - 1e-9)
        hi = bisect.bisect_right(self.t, t_eval + 1e-9)
        if hi <= lo:
            return None
        ts = np.asarray(self.t[lo:hi]) - t_eval
        ps = np.asarray(self.xy[lo:hi])
        if len(ts) < 2:
            return ps[-1] + 0.0, None
        # a quadratic once there are enough samples: velocity at the window's end without the
        # half-window lag of a line fit (robots on arcs accelerate sideways)
        degree = 2 if len(ts) >= 4 else 1
        A = np.vander(ts, degree + 1, increasing=True)
        coef, *_ = np.linalg.lstsq(A, ps, rcond=None)
        return coef[0], coef[1]


class Measurement(NamedTuple):
    """Visual measurements of one neighbour at one instant; flow/loom NaN if not estimable.
    (A tuple: one is made per neighbour per tick, and a frozen dataclass cost 1 us each.)"""

    rid: str
    range: float
    bearing: float
    flow: float
    loom: float


class VisualEstimator:
    """Own pose and neighbour tracks of one agent.

    Fixed graph: one track per neighbour, for the whole run. ``switching`` (sensing graphs):
    a track is created when a robot of ``neighbours`` is first seen and expires once unseen
    for stale_s; flow and loom are estimated only from a track that spans at least half the
    derivative window (a younger one has too few samples for a velocity)."""

    def __init__(self, neighbours, window_s: float, stale_s: float, switching: bool = False,
                 keep: int = MAX_SAMPLES):
        self.window_s = window_s
        self.stale_s = stale_s
        self.switching = switching
        self.keep = keep  # samples a track keeps (samples_for the run's rate)
        self.allowed = frozenset(neighbours)
        self.own = Track(keep=keep)
        self.own_theta: dict[float, float] = {}
        self.tracks = {} if switching else {rid: Track(keep=keep) for rid in neighbours}
        self.counts = {"duplicate": 0, "stale_neighbour": 0}
        if switching:
            self.counts.update(tracks_created=0, tracks_expired=0, rates_immature=0)

    def add_own(self, t: float, x: float, y: float, theta: float) -> bool:
        if not math.isfinite(theta) or not self.own.add(t, x, y):
            self.counts["duplicate"] += 1
            return False
        self.own_theta[t] = theta
        if len(self.own_theta) > self.keep:  # the headings of the stamps the own track still holds
            for old in [s for s in self.own_theta if s < self.own.t[0]]:
                del self.own_theta[old]
        return True

    def add_neighbour(self, rid: str, t: float, x: float, y: float) -> bool:
        track = self.tracks.get(rid)
        if track is None and self.switching and rid in self.allowed:
            track = self.tracks[rid] = Track(keep=self.keep)
            self.counts["tracks_created"] += 1
        if track is None or not track.add(t, x, y):
            self.counts["duplicate"] += 1
            return False
        return True

    def expire(self, t: float) -> None:
        """switching: forget the tracks of robots unseen since t - stale_s."""
        for rid in [r for r, tr in self.tracks.items() if t - tr.newest() > self.stale_s]:
            del self.tracks[rid]
            self.counts["tracks_expired"] += 1

    def mature(self, track: Track, t: float) -> bool:
        """Long enough for a velocity: samples spanning half the window up to t (switching)."""
        return not self.switching or (len(track.t) >= 3 and t - track.t[0] >= 0.5 * self.window_s - 1e-9)

    def has_all(self, t: float, ids=None) -> bool:
        """True if every neighbour (or each of ids) has a sample stamped t (the tick is complete)."""
        if ids is not None:
            return all(rid in self.tracks and self.tracks[rid].at(t) is not None for rid in ids)
        return all(tr.at(t) is not None for tr in self.tracks.values())

    def measure(self, t: float, omega_self: float, rates: bool = True,
                only=None) -> tuple[list[Measurement], list[str]]:
        """Measurements of the fresh neighbours at own-pose time t, and the stale ones' ids.

        ``rates`` False (the bearing-only laws (19), (22)): range and bearing only, from the
        samples stamped t, with no track fitted unless a sample of t is missing; flow and loom
        are NaN. Range and bearing are the same either way. ``only`` (switching): the ids
        seen at t, in that order; the others are not neighbours now, not stale."""
        theta = self.own_theta.get(t)
        p_own = self.own.at(t)
        if p_own is None or theta is None:
            raise ValueError(f"no own pose stamped {t}")
        px, py = p_own
        v_i = self.own.fit(t, self.window_s)[1] if rates else None
        out, stale = [], []
        chosen = self.tracks.items() if only is None else [(r, self.tracks[r]) for r in only if r in self.tracks]
        stale_s, atan2, pi, sqrt, nan = self.stale_s, math.atan2, math.pi, math.sqrt, math.nan
        for rid, track in chosen:
            ts = track.t
            if not rates and ts and ts[-1] == t:  # the usual tick of a bearing-only law: this tick's sample
                ex, ey = track.xy[-1]
                rx, ry = ex - px, ey - py
                l2 = rx * rx + ry * ry
                if l2 > 0.0:  # the same arithmetic as below, without its branches
                    out.append(Measurement(rid, sqrt(l2), (atan2(ry, rx) - theta + pi) % TWO_PI - pi, nan, nan))
                    continue
            if not ts or t - ts[-1] > stale_s:
                stale.append(rid)
                continue
            exact = track.xy[-1] if ts[-1] == t else track.at(t)
            fit = track.fit(t, self.window_s) if rates or exact is None else None
            if exact is None and fit is None:
                stale.append(rid)
                continue
            # plain floats per neighbour: numpy's per-call cost was most of a 49-neighbour tick
            rx, ry = (exact[0] - px, exact[1] - py) if exact is not None else (float(fit[0][0]) - px, float(fit[0][1]) - py)
            l2 = rx * rx + ry * ry
            if l2 <= 0.0:
                stale.append(rid)
                continue
            bearing = (atan2(ry, rx) - theta + pi) % TWO_PI - pi  # wrap_angle, to [-pi, pi)
            young = rates and not self.mature(track, t)
            if young:  # only ever in switching mode
                self.counts["rates_immature"] += 1
            if fit is None or fit[1] is None or v_i is None or young:
                flow = loom = math.nan
            else:
                dx, dy = float(fit[1][0] - v_i[0]), float(fit[1][1] - v_i[1])
                flow = (rx * dy - ry * dx) / l2 - omega_self
                loom = (rx * dx + ry * dy) / l2
            out.append(Measurement(rid, sqrt(l2), bearing, flow, loom))
        self.counts["stale_neighbour"] += len(stale)
        return out, stale
