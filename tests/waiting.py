"""Waiting on a condition another process makes true, with a deadline: files it writes, a
process table. These have no event to wait on, so the condition is polled; this is the one
place that does it (tests synchronise on conditions, never on a fixed sleep)."""

from __future__ import annotations

import time


def poll(cond, timeout_s: float, every_s: float = 0.1):
    """cond()'s first truthy value within timeout_s, else its last (falsy) one."""
    end = time.monotonic() + timeout_s
    while True:
        got = cond()
        if got or time.monotonic() >= end:
            return got
        time.sleep(every_s)  # the poll's period: the deadline above ends the wait


def wait_until(cond, timeout_s: float, what: str, every_s: float = 0.1):
    """cond()'s first truthy value; AssertionError naming what after timeout_s."""
    got = poll(cond, timeout_s, every_s)
    if not got:
        raise AssertionError(f"timed out after {timeout_s:g} s waiting for {what}")
    return got
