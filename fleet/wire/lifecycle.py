"""Process lifecycle helpers: signal-driven stop events (shared by every node)."""

from __future__ import annotations

import os
import signal
import threading

EXIT_WITH_PARENT = "FLEET_EXIT_WITH_PARENT"


def stop_event() -> threading.Event:
    """An Event set by SIGINT or SIGTERM, so nodes leave their loops and close sessions."""
    ev = threading.Event()

    def handler(_signum, _frame):
        ev.set()

    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)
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
