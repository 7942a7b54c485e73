"""Child processes of the supervisor: own process groups, logs to files, clean stop.

Started with subprocess (fork+exec, no Python code runs in the child before exec), so it is
safe after a Zenoh session is open. Each child gets FLEET_EXIT_WITH_PARENT=1 and leaves by
itself if the supervisor dies.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

from fleet.wire.lifecycle import EXIT_WITH_PARENT


@dataclass
class Child:
    name: str
    proc: subprocess.Popen
    log: Path

    @property
    def pid(self) -> int:
        return self.proc.pid

    def alive(self) -> bool:
        return self.proc.poll() is None

    def tail(self, lines: int = 5) -> str:
        try:
            return "\n".join(self.log.read_text(errors="replace").splitlines()[-lines:])
        except OSError:
            return ""


def python_argv(module: str, *args: str) -> list[str]:
    return [sys.executable, "-m", module, *args]


def spawn(name: str, argv: list[str], logdir: Path, stdout_pipe: bool = False) -> Child:
    logdir.mkdir(parents=True, exist_ok=True)
    log = logdir / f"{name}.log"
    env = {**os.environ, EXIT_WITH_PARENT: "1", "PYTHONUNBUFFERED": "1"}
    with open(log, "ab") as f:
        proc = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE if stdout_pipe else f,
                                stderr=f, start_new_session=True, env=env)
    return Child(name, proc, log)


def signal_group(child: Child, sig: int) -> None:
    try:
        os.killpg(child.proc.pid, sig)
    except (ProcessLookupError, PermissionError):
        pass


def stop_all(children: list[Child], grace_s: float = 5.0) -> dict[str, int | None]:
    """SIGINT every child's group, wait up to grace_s, then SIGKILL what is left. Exit codes."""
    for c in children:
        if c.alive():
            signal_group(c, signal.SIGINT)
    end = time.monotonic() + grace_s
    for c in children:
        try:
            c.proc.wait(timeout=max(0.0, end - time.monotonic()))
        except subprocess.TimeoutExpired:
            pass
    for c in children:
        if c.alive():
            signal_group(c, signal.SIGKILL)
            c.proc.wait()
        else:
            signal_group(c, signal.SIGKILL)  # anything the child itself left in its group
    return {c.name: c.proc.returncode for c in children}


class LineReader:
    """Reads a child's stdout lines on a thread; wait_for(prefix, timeout) returns the line."""

    def __init__(self, child: Child):
        self.child = child
        self.lines: list[str] = []
        self._cond = threading.Condition()
        self._eof = False
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for raw in self.child.proc.stdout:
            with self._cond:
                self.lines.append(raw.decode(errors="replace").rstrip("\n"))
                self._cond.notify_all()
        with self._cond:
            self._eof = True
            self._cond.notify_all()

    def wait_for(self, prefix: str, timeout_s: float) -> str | None:
        end = time.monotonic() + timeout_s
        with self._cond:
            while True:
                for line in self.lines:
                    if line.startswith(prefix):
                        return line
                left = end - time.monotonic()
                if self._eof or left <= 0:
                    return None
                self._cond.wait(left)
