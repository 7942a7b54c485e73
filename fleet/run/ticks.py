"""What the recording holds of the run's clock: which ticks, the newest tick each robot's
commands answer, and each robot's longest stretch without a command (pure, thread-safe).

Kept by the recorder process on what it has written, from numbers read out of the payload
bytes (fleet.view.scan: the clock's seq and t, a command's seq and t), never a full decode: the
recorder's path stays bytes to disk. A payload whose numbers cannot be read counts for
nothing here; analysis decodes every recorded payload with its model afterwards.
"""

from __future__ import annotations

import threading


def ranges(ks) -> list[tuple[int, int]]:
    """Sorted ints as (first, last) runs."""
    out: list[tuple[int, int]] = []
    for k in ks:
        if out and out[-1][1] == k - 1:
            out[-1] = (out[-1][0], k)
        else:
            out.append((k, k))
    return out


def missing_from(recorded: list[tuple[int, int]], ticks: int) -> list[tuple[int, int]]:
    """The ticks below `ticks` outside the recorded (first, last) ranges, as ranges."""
    have = bytearray(ticks)
    for a, b in recorded:
        for k in range(a, min(b, ticks - 1) + 1):
            have[k] = 1
    return ranges(k for k in range(ticks) if not have[k])


def gaps_over(cmd_gap_s: dict[str, float], longer_than_s: float) -> dict[str, float]:
    """The robots whose longest gap between commands exceeds longer_than_s (rounded, sorted)."""
    return {r: round(g, 3) for r, g in sorted(cmd_gap_s.items()) if g > longer_than_s}


class TickBook:
    def __init__(self, last_seq: int):
        # one bit a tick (an hour at 20 Hz is 9 kB; a set of ints grew by 10 MB an hour,
        # docs/benchmarks.md); seqs off the run's clock are not ticks of it
        self.last_seq = last_seq
        self._ticks = bytearray((last_seq >> 3) + 1)
        self.n_ticks = 0
        self.answered: dict[str, int] = {}  # the newest tick each robot's recorded commands answer
        self._clock_t = float("-inf")  # sim time of the newest tick recorded
        self._last_cmd_t: dict[str, float] = {}
        self.cmd_gap_s: dict[str, float] = {}
        self.cv = threading.Condition()

    def on_clock(self, seq: int | None, t: float | None) -> None:
        with self.cv:
            if seq is not None and seq == int(seq) and 0 <= seq <= self.last_seq:
                s = int(seq)
                if not self._ticks[s >> 3] & (1 << (s & 7)):
                    self._ticks[s >> 3] |= 1 << (s & 7)
                    self.n_ticks += 1
            if t is not None and t > self._clock_t:
                self._clock_t = t
            self.cv.notify_all()

    def on_cmd(self, rid: str, seq: float | None, t: float | None) -> None:
        """A command of rid was recorded. Its gap is measured by the time it reached the
        recording (its tick, or the newest tick recorded when it came later): a backlog
        answered in a burst after a stall is no answer in its time."""
        with self.cv:
            if seq is not None and seq > self.answered.get(rid, -1):
                self.answered[rid] = int(seq)
            if t is not None:
                t = max(t, self._clock_t)
                last = self._last_cmd_t.get(rid)
                if last is not None and t > last:
                    self.cmd_gap_s[rid] = max(self.cmd_gap_s.get(rid, 0.0), t - last)
                if last is None or t > last:
                    self._last_cmd_t[rid] = t
            self.cv.notify_all()

    def missing(self, ticks: int) -> list[tuple[int, int]]:
        """The ticks below `ticks` whose clock is not recorded, as (first, last) ranges."""
        return missing_from(self.recorded(), ticks)

    def recorded(self) -> list[tuple[int, int]]:
        """The ticks whose clock is recorded, as (first, last) ranges."""
        with self.cv:
            return ranges(k for k in range(self.last_seq + 1) if self._ticks[k >> 3] & (1 << (k & 7)))

    def gaps(self, longer_than_s: float) -> dict[str, float]:
        with self.cv:
            return gaps_over(self.cmd_gap_s, longer_than_s)

    def wait_ticks(self, ticks: int, timeout_s: float) -> bool:
        with self.cv:
            return self.cv.wait_for(lambda: self.n_ticks >= ticks, timeout_s)

    def wait_answered(self, seq: int, robots, timeout_s: float) -> bool:
        with self.cv:
            return self.cv.wait_for(lambda: all(self.answered.get(r, -1) >= seq for r in robots), timeout_s)
