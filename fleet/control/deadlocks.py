"""Deadlocks under the safety filter (pure numpy): detection from what each robot knows, and
the turn that resolves one (fleet.control.safety asks its filter for it, so no resolution can
bring two bodies closer than the barrier allows). docs/safety.md, Steering."""

from __future__ import annotations

import numpy as np


def open_side(omega_max: float, theta, delta, in_range):
    """The turn rate that heads a robot for the open side: away from the robots in range,
    weighted by nearness (the sum of delta / |delta|^2), at up to omega_max; where that is no
    direction (boxed in evenly, or alone), the rotational rule: clockwise."""
    d2 = np.maximum(np.sum(delta * delta, axis=-1), 1e-12)
    w = np.where(in_range, 1.0 / d2, 0.0)
    away = np.sum(delta * w[..., None], axis=-2)  # (..., n, 2)
    strength = np.hypot(away[..., 0], away[..., 1])
    err = np.angle(np.exp(1j * (np.arctan2(away[..., 1], away[..., 0]) - theta)))
    toward = np.clip(4.0 * err, -omega_max, omega_max)
    return np.where(strength > 1e-6, toward, -omega_max)


STAND = 0.1  # a robot under this share of its law's speed stands
MOVED_S = 1.0  # a deadlock ends when the robot has moved at half its law's speed this long


class Deadlocks:
    """Deadlock detection for n robots, each from what it knows: its law's speed and the speed
    the filter let it drive. A robot that stands (v < STAND of its law's v, the law wanting v >
    0) for deadlock_s is in deadlock; it then turns for the open side (open_side) until it has
    driven at half its law's speed for MOVED_S, and the episode ends. The filter still chooses
    its command, so the resolution cannot bring two bodies closer than the barrier allows.
    Counts every episode, its length (from the first tick it stood) and the longest."""

    def __init__(self, n: int, tau: float, detect_s: float):
        self.tau, self.detect_s = tau, detect_s
        self.stood = np.zeros(n)
        self.moved = np.zeros(n)
        self.active = np.zeros(n, bool)
        self.length = np.zeros(n)
        self.episodes = np.zeros(n, int)
        self.total_s = np.zeros(n)
        self.longest_s = np.zeros(n)

    def update(self, v_law, v) -> None:
        v_law, v = np.ravel(v_law), np.ravel(v)
        standing = (v_law > 0) & (np.abs(v) < STAND * v_law)
        self.stood = np.where(standing, self.stood + self.tau, 0.0)
        start = ~self.active & (self.stood >= self.detect_s - 1e-9)
        self.length = np.where(start, self.stood, self.length)
        self.episodes += start
        self.active |= start
        going = self.active & ~start
        self.length = np.where(going, self.length + self.tau, self.length)
        self.moved = np.where(self.active & (np.abs(v) >= 0.5 * v_law), self.moved + self.tau, 0.0)
        done = self.active & (self.moved >= MOVED_S - 1e-9)
        self.total_s += np.where(done, self.length, 0.0)
        self.longest_s = np.maximum(self.longest_s, np.where(self.active, self.length, 0.0))
        self.active &= ~done
        self.moved = np.where(done, 0.0, self.moved)

    def summary(self) -> dict:
        """Episodes, seconds in deadlock (the open ones to now), the longest, and those open."""
        total = self.total_s + np.where(self.active, self.length, 0.0)
        return {"deadlocks": int(self.episodes.sum()), "deadlock_s": round(float(total.sum()), 3),
                "deadlock_longest_s": round(float(self.longest_s.max(initial=0.0)), 3),
                "deadlocked_at_end": int(self.active.sum())}
