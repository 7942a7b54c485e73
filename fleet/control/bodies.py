"""Robot bodies: contacts between robots and with the arena, in continuous time (pure numpy).

A robot is a disc of radius r about its centre; two robots touch when their centres come
closer than 2 r. Contacts are judged on the true poses over every integration step, not only
at samples: over a step each centre moves along a chord of its arc, and the closest approach
of two chords is exact (``segment_closest``). The chord of an arc of length L and curvature
kappa is off the arc by at most L^2 kappa / 8: 4e-6 m for the tracker's 10 ms substeps and
9e-5 m for fleet sim's 50 ms steps at Scarab limits (0.2 m/s, 1.5 rad/s).

What the plant does at a contact (robots.on_contact): ``stop`` puts both robots where they
touched and keeps them there for the rest of the run, as a crash would; ``pass`` lets them
through (the paper's point robots), counting each time a pair comes into contact. The arena
is convex: a chord that leaves it ends outside, so checking the step's end is exact.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

ARENA = -1  # the partner of a contact with the arena's edge


def segment_closest(d0, d1):
    """Closest approach of two points moving linearly: d0, d1 (..., 2) are their offset at the
    step's start and end. Returns (squared distance, the fraction s in [0, 1] where it is)."""
    d0 = np.asarray(d0, float)
    dd = np.asarray(d1, float) - d0
    a = dd[..., 0] * dd[..., 0] + dd[..., 1] * dd[..., 1]
    b = d0[..., 0] * dd[..., 0] + d0[..., 1] * dd[..., 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(a > 0, np.clip(-b / np.where(a > 0, a, 1.0), 0.0, 1.0), 0.0)
    m = d0 + s[..., None] * dd
    return m[..., 0] * m[..., 0] + m[..., 1] * m[..., 1], s


def first_touch(d0, d1, distance: float) -> float:
    """The first fraction s of the step at which |d0 + s (d1 - d0)| = distance (0 if they are
    already that close at the start)."""
    d0 = np.asarray(d0, float)
    dd = np.asarray(d1, float) - d0
    c = float(d0 @ d0) - distance * distance
    if c <= 0:
        return 0.0
    a, b = float(dd @ dd), float(d0 @ dd)
    disc = b * b - a * c
    if a == 0 or disc < 0:
        return 1.0
    return min(1.0, max(0.0, (-b - math.sqrt(disc)) / a))


@dataclass
class Contact:
    t: float  # sim time of the touch [s]
    a: int  # robot index
    b: int  # robot index, or ARENA
    distance: float  # closest centre distance over the step (to the edge for ARENA) [m]


@dataclass
class Bodies:
    """The contacts of one experiment's robots, step by step (the tracker's and fleet sim's)."""

    n: int
    radius: float
    mode: str = "stop"  # robots.on_contact
    arena: tuple[float, float, float, float] | None = None
    reach: float = 0.0  # the most two centres can close in on each other in one check window [m]
    contacts: list[Contact] = field(default_factory=list)
    count: int = 0

    def __post_init__(self):
        self.touching = np.zeros((self.n, self.n), bool)  # pass mode: pairs in contact now (one count per entry)
        self.out = np.zeros(self.n, bool)  # pass mode: robots outside the arena now
        self.crashed = np.zeros(self.n, bool)  # stop mode: robots stopped by a contact
        self.iu = np.triu_indices(self.n, 1)
        self.pairs = (np.empty(0, int), np.empty(0, int))
        self.stop_at = np.ones(self.n)  # the fraction of the last step each robot travelled

    @property
    def active(self) -> bool:
        return self.radius > 0 and (self.n > 1 or self.arena is not None)

    def near_pairs(self, p) -> None:
        """Broad phase, once per tick: the pairs that could touch before the next call (centres
        closer than 2 r + reach); the others cannot, whatever they do."""
        if self.n < 2 or self.radius <= 0:
            return
        i, j = self.iu
        d = p[i] - p[j]
        lim = 2 * self.radius + self.reach
        close = d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] < lim * lim
        self.pairs = (i[close], j[close])

    def step(self, p0, p1, t0: float, t1: float):
        """Check one step of the true centres p0 -> p1 (n, 2); returns p1, with robots that touched
        moved back to where they touched (stop mode). New contacts go to self.contacts."""
        if not self.active:
            return p1
        p1 = np.array(p1, float)
        if self.mode == "stop" and np.count_nonzero(self.crashed):  # a stopped robot stays where it touched
            p1[self.crashed] = p0[self.crashed]
        stop_at = np.ones(self.n)  # per robot: the fraction of the step it gets to travel
        new = []
        i, j = self.pairs
        if len(i):
            d0, d1 = p0[i] - p0[j], p1[i] - p1[j]
            dist2, _ = segment_closest(d0, d1)
            lim = 2 * self.radius
            hit = dist2 < lim * lim
            for k in np.flatnonzero(hit | self.touching[i, j]):
                a, b = int(i[k]), int(j[k])
                if not hit[k]:
                    self.touching[a, b] = False  # pass mode: the pair came apart
                    continue
                if self.touching[a, b] or (self.crashed[a] and self.crashed[b]):
                    continue
                s = first_touch(d0[k], d1[k], lim)
                new.append(Contact(t0 + s * (t1 - t0), a, b, math.sqrt(float(dist2[k]))))
                if self.mode == "stop":
                    for r in (a, b):
                        stop_at[r] = min(stop_at[r], 0.0 if self.crashed[r] else s)
                else:
                    self.touching[a, b] = True
        if self.arena is not None:
            new += self._arena(p0, p1, t0, t1, stop_at)
        self.stop_at = stop_at
        if self.mode == "stop":
            moved = stop_at < 1.0
            if np.count_nonzero(moved):  # (most substeps nobody touches: no indexing then)
                p1[moved] = p0[moved] + stop_at[moved, None] * (p1[moved] - p0[moved])
                self.crashed |= moved
        new.sort(key=lambda c: c.t)
        self.contacts += new
        self.count += len(new)
        return p1

    def _arena(self, p0, p1, t0, t1, stop_at) -> list[Contact]:
        x0, x1, y0, y1 = self.arena
        r = self.radius
        lo, hi = np.array([x0 + r, y0 + r]), np.array([x1 - r, y1 - r])
        outside = np.any((p1 < lo) | (p1 > hi), axis=1)
        new = []
        for k in np.flatnonzero(outside | self.out):
            if not outside[k]:
                self.out[k] = False
                continue
            if self.out[k] or self.crashed[k]:
                continue
            # the fraction of the chord inside the box (p0 is inside: the box is convex)
            dp = p1[k] - p0[k]
            s = 1.0
            for axis in (0, 1):
                if p1[k, axis] > hi[axis] and dp[axis] > 0:
                    s = min(s, (hi[axis] - p0[k, axis]) / dp[axis])
                if p1[k, axis] < lo[axis] and dp[axis] < 0:
                    s = min(s, (lo[axis] - p0[k, axis]) / dp[axis])
            s = max(0.0, s)
            edge = float(np.min(np.concatenate([p1[k] - (lo - r), (hi + r) - p1[k]])))
            new.append(Contact(t0 + s * (t1 - t0), int(k), ARENA, edge))
            if self.mode == "stop":
                stop_at[k] = min(stop_at[k], s)
            else:
                self.out[k] = True
        return new

    def record(self, ids) -> dict:
        """The contacts as a summary reports them: count, first time, robots (the first 20)."""
        first = self.contacts[0].t if self.contacts else None
        return contact_record(self.count, first, [[ids[c.a], "arena" if c.b == ARENA else ids[c.b], round(c.t, 4)]
                                                  for c in self.contacts[:MAX_LISTED]],
                              int(self.crashed.sum()))


MAX_LISTED = 20


def contact_record(count: int, first_t: float | None, pairs: list, crashed: int = 0) -> dict:
    return {"count": int(count), "first_t": first_t, "pairs": pairs, "stopped_robots": int(crashed)}


def from_samples(t, xy, radius: float, ids, arena=None) -> dict:
    """Contacts over sampled truth (T, n, 2), chord by chord between samples (the reference
    when the plant's own count is not at hand, e.g. an old recording). A pair stopped at its
    touch sits at 2 r to rounding: within 1 um counts."""
    xy = np.asarray(xy, float)
    t = np.asarray(t, float)
    T, n = xy.shape[:2]
    if radius <= 0 or T == 0:
        return contact_record(0, None, [])
    name = (lambda k: "arena" if k == ARENA else ids[k])
    iu = np.triu_indices(n, 1)
    lim2 = (2 * radius + 1e-6) ** 2
    pairs, first, count = [], None, 0
    if n > 1:
        rel = xy[:, iu[0]] - xy[:, iu[1]]  # (T, P, 2)
        if T > 1:
            dist2, s = segment_closest(rel[:-1], rel[1:])
            when = t[:-1, None] + s * (t[1:] - t[:-1])[:, None]
        else:
            dist2, when = np.sum(rel * rel, axis=-1), np.broadcast_to(t[:, None], rel.shape[:2])
        hit = dist2 < lim2
        entered = hit & ~np.vstack([np.zeros((1, hit.shape[1]), bool), hit[:-1]])
        for k, p in zip(*np.nonzero(entered)):
            pairs.append([int(iu[0][p]), int(iu[1][p]), float(when[k, p])])
        count += int(entered.sum())
    if arena is not None:
        x0, x1, y0, y1 = arena
        r = radius - 1e-6
        out = (xy[..., 0] < x0 + r) | (xy[..., 0] > x1 - r) | (xy[..., 1] < y0 + r) | (xy[..., 1] > y1 - r)
        entered = out & ~np.vstack([np.zeros((1, n), bool), out[:-1]])
        for k, a in zip(*np.nonzero(entered)):
            pairs.append([int(a), ARENA, float(t[k])])
        count += int(entered.sum())
    pairs.sort(key=lambda p: p[2])
    if pairs:
        first = pairs[0][2]
    return contact_record(count, first, [[name(a), name(b), round(w, 4)] for a, b, w in pairs[:MAX_LISTED]])


CONTACT_PREFIX = "contact "


def contact_detail(a: str, b: str, t: float, distance: float, radius: float) -> str:
    """The text of a contact fault on tracker/events; parse_contact reads it back."""
    what = (f"centres {distance:.3f} m apart, under 2 x radius {2 * radius:g} m" if b != "arena" else
            "its body crossed the arena's edge")
    return f"{CONTACT_PREFIX}{a} {b} at t = {t:.4f} s: {what}"


def parse_contact(detail: str) -> tuple[str, str] | None:
    """(a, b) of a contact fault's detail, or None if it is not one."""
    if not detail.startswith(CONTACT_PREFIX):
        return None
    parts = detail[len(CONTACT_PREFIX):].split(" ", 2)
    return (parts[0], parts[1]) if len(parts) >= 2 else None
