"""Process lifecycle helpers: signal-driven stop events (shared by every node)."""

from __future__ import annotations

import faulthandler
import os
import signal
import threading
import time

EXIT_WITH_PARENT = "FLEET_EXIT_WITH_PARENT"
WAKE_S = 0.5  # the longest a stop event's wait sleeps before the main thread runs bytecode again


class StopEvent(threading.Event):
    """A stop that also sets the events its node sleeps on (also_wakes), so a node blocked on
    its own timer event leaves at once, not when the timer runs out."""

    def __init__(self):
        super().__init__()
        self._also: list[threading.Event] = []

    def also_wakes(self, ev: threading.Event) -> None:
        self._also.append(ev)
        if self.is_set():
            ev.set()

    def set(self) -> None:
        super().set()
        for ev in self._also:
            ev.set()

    def wait(self, timeout: float | None = None) -> bool:
        """As Event.wait, but waking at least twice a second: Python runs a signal's handler only
        in the main thread, when it next runs bytecode, and a SIGINT the kernel hands to one of
        zenoh's threads would leave a main thread asleep in a long wait deaf to it (a router
        stopped so did not leave until SIGKILL)."""
        end = None if timeout is None else time.monotonic() + timeout
        while True:
            left = WAKE_S if end is None else min(WAKE_S, end - time.monotonic())
            if left <= 0:
                return self.is_set()
            if super().wait(left):
                return True


def stop_event() -> StopEvent:
    """An Event set by SIGINT or SIGTERM, so nodes leave their loops and close sessions."""
    ev = StopEvent()

    def handler(_signum, _frame):
        # not ev.set() here: the handler runs in the main thread between two bytecodes, and if
        # that thread is inside the event's own wait (holding its condition's lock, which is
        # not reentrant) set() would wait for that lock for ever: the node would never stop
        # (a SIGTERM test timed out once under load; tests/unit/test_lifecycle.py pins the
        # window). A thread takes the lock once the main thread lets go of it.
        threading.Thread(target=ev.set, name="stop", daemon=True).start()

    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)
    # `kill -USR1` prints every thread's stack to stderr: what a node that does not leave is
    # waiting on, without stopping it
    faulthandler.register(signal.SIGUSR1, all_threads=True)
    if os.environ.get(EXIT_WITH_PARENT) == "1":
        _watch_parent(ev)
    return ev


def _watch_parent(ev: threading.Event) -> None:
    """Set ev when the parent process dies (we are re-parented), so a supervisor killed with
    SIGKILL leaves no orphans: its children run in their own process groups."""
    parent = os.getppid()

    def loop():
        while not ev.wait(0.2):
            if os.getppid() != parent:
                ev.set()

    threading.Thread(target=loop, name="parent-watch", daemon=True).start()
