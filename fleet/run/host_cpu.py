"""What this host's CPUs did during a run, from /proc/stat (Linux; None elsewhere).

A virtual machine's hypervisor can take a large share of its vCPUs' time (steal: 20-50 % in
bursts on the shared 2-core machine of docs/benchmarks.md). A realtime run cannot keep its
ticks on CPU it does not get, so a run's report says how much was taken, beside its misses.
"""

from __future__ import annotations

from pathlib import Path

STAT = Path("/proc/stat")


def snapshot(stat: Path = STAT) -> tuple[int, ...] | None:
    """The aggregate cpu line's jiffies (user nice system idle iowait irq softirq steal), or None."""
    try:
        first = stat.read_text().split("\n", 1)[0].split()
    except OSError:
        return None
    if len(first) < 9 or first[0] != "cpu":
        return None
    try:
        return tuple(int(v) for v in first[1:9])
    except ValueError:
        return None


def between(a: tuple[int, ...] | None, b: tuple[int, ...] | None) -> dict | None:
    """{steal_frac, busy_frac} of all CPU time from snapshot a to snapshot b: what the hypervisor
    took, and what this host's own processes used (user, nice, system, irq, softirq)."""
    if a is None or b is None:
        return None
    d = [y - x for x, y in zip(a, b)]
    total = sum(d)
    if total <= 0 or min(d) < 0:
        return None
    user, nice, system, _idle, _iowait, irq, softirq, steal = d
    return {"steal_frac": steal / total, "busy_frac": (user + nice + system + irq + softirq) / total}
