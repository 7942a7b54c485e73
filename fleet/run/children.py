"""Child processes of the supervisor: own process groups, logs to files, clean stop.

Every child leads a process session of its own, and so a process group (a stop signals the
group), forked agents too. The session matters for the CPU: with the kernel's autogroup on
(`kernel.sched_autogroup_enabled`, the default of most distributions) the scheduler shares a
loaded CPU between sessions first. One session a process gives every fleet process the share
it would have without autogroup, beside anything else on the host (a ROS 2 driver, a second
run); children sharing a session would share one share between them (docs/benchmarks.md).

Started with subprocess (fork+exec, no Python code runs in the child before exec), so it is
safe after a Zenoh session is open. Each child gets FLEET_EXIT_WITH_PARENT=1 and leaves by
itself if the supervisor dies. Agents, the tracker, the routers and the recorder may instead be
forked by ForkServer (a subprocess that never opens a session: fleet.run.forkserver); a Child
then holds a Forked, the part of Popen it uses, and its stdout is its log (the recorder's
stdin and stdout are pipes to the supervisor, handed to the server over a unix socket).
"""

from __future__ import annotations

import json
import os
import signal
import socket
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


def spawn(name: str, argv: list[str], logdir: Path, stdout_pipe: bool = False, stdin_pipe: bool = False) -> Child:
    logdir.mkdir(parents=True, exist_ok=True)
    log = logdir / f"{name}.log"
    env = {**os.environ, EXIT_WITH_PARENT: "1", "PYTHONUNBUFFERED": "1"}
    with open(log, "ab") as f:
        proc = subprocess.Popen(argv, stdin=subprocess.PIPE if stdin_pipe else subprocess.DEVNULL,
                                stdout=subprocess.PIPE if stdout_pipe else f, stderr=f, start_new_session=True,
                                env=env)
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
            dump_stacks(c)
            signal_group(c, signal.SIGKILL)
            c.proc.wait()
        else:
            signal_group(c, signal.SIGKILL)  # anything the child itself left in its group
    return {c.name: c.proc.returncode for c in children}


def dump_stacks(child: Child, timeout_s: float = 1.0) -> None:
    """Before a child that outstayed its grace is killed: its threads' stacks to its log
    (every fleet node dumps them on SIGUSR1: fleet.wire.lifecycle), so the log says where it
    was stuck. Waits until the log has stopped growing, or the child ended of the signal."""
    try:
        size = child.log.stat().st_size
        os.kill(child.pid, signal.SIGUSR1)
    except OSError:
        return
    end, grown = time.monotonic() + timeout_s, None
    while time.monotonic() < end:
        try:
            child.proc.wait(timeout=0.05)
            return
        except subprocess.TimeoutExpired:
            pass
        try:
            now = child.log.stat().st_size
        except OSError:
            return
        if grown is not None and now == grown:  # it wrote, then nothing for one more look: done
            return
        grown = now if now > size else None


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


def wait_logged_line(child: Child, prefix: str, timeout_s: float) -> str | None:
    """The first line of the child's log that starts with prefix (a forked child's stdout is its
    log: no pipe to read); None once the child has ended without writing it, or after timeout_s."""
    end = time.monotonic() + timeout_s
    pos, partial = 0, b""
    while True:
        ended = not child.alive()  # before reading: a line written just before the end is read
        try:
            with open(child.log, "rb") as f:
                f.seek(pos)
                data = f.read()
        except FileNotFoundError:
            data = b""
        pos += len(data)
        *lines, partial = (partial + data).split(b"\n")
        for raw in lines:
            line = raw.decode(errors="replace").rstrip("\r")
            if line.startswith(prefix):
                return line
        left = end - time.monotonic()
        if ended or left <= 0:
            return None
        try:
            child.proc.wait(timeout=min(0.02, left))  # the next look, or at once if it ends
        except subprocess.TimeoutExpired:
            pass


class Forked:
    """The part of subprocess.Popen a Child uses, for a process the fork server made: its
    exit comes from the server's report (it is the server's child, not ours)."""

    def __init__(self, pid: int, stdin=None, stdout=None):
        self.pid = pid
        self.stdin, self.stdout = stdin, stdout  # our ends of its pipes, when it was given them
        self.returncode: int | None = None
        self._done = threading.Event()

    def kill(self) -> None:
        try:
            os.kill(self.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass

    def ended(self, code: int) -> None:
        self.returncode = code
        self._done.set()

    def poll(self) -> int | None:
        return self.returncode

    def wait(self, timeout: float | None = None) -> int:
        if not self._done.wait(timeout):
            raise subprocess.TimeoutExpired("forked", timeout)
        return self.returncode


PRELOAD_LAW = "FLEET_PRELOAD_LAW"  # [module, file, sha256] of a custom law the fork server imports
FORK_SOCKET = "FLEET_FORK_SOCKET"  # the fd of the fork server's end of the socket pipes are handed over


class ForkServer:
    """fleet.run.forkserver as a subprocess (fork+exec: a fresh interpreter that never opens a
    Zenoh session, so forking in it is safe whatever the supervisor has open); spawn() forks an
    agent from it in milliseconds. The constructor returns at once: the server imports while
    the supervisor starts the router."""

    def __init__(self, logdir: Path, timeout_s: float = 60.0, law=None):
        logdir.mkdir(parents=True, exist_ok=True)
        self.log = logdir / "forkserver.log"
        env = {**os.environ, EXIT_WITH_PARENT: "1", "PYTHONUNBUFFERED": "1"}
        if law is not None and law.name == "custom":  # its agents' law, imported once (and checked) with the rest
            env[PRELOAD_LAW] = json.dumps([law.function.partition(":")[0], law.file, law.sha256])
        # a unix socket beside its stdin: the pipes of a child that talks over stdin/stdout (the
        # recorder) are handed over it (SCM_RIGHTS), so no other child ever holds their ends
        self._fds, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        env[FORK_SOCKET] = str(theirs.fileno())
        try:
            with open(self.log, "ab") as f:
                self.proc = subprocess.Popen(python_argv("fleet.run.forkserver"), stdin=subprocess.PIPE,
                                             stdout=subprocess.PIPE, stderr=f, start_new_session=True, env=env,
                                             pass_fds=(theirs.fileno(),))
        finally:
            theirs.close()
        self._send_lock = threading.Lock()
        self._cond = threading.Condition()
        self._pids: dict[int, int] = {}  # request id -> pid
        self._procs: dict[int, Forked] = {}
        self._early: dict[int, int] = {}  # exits reported before their Forked was made
        self._errors: dict[int, str] = {}  # request id -> why it was not forked
        self._ready = False
        self._eof = False
        self._next = 0
        self.timeout_s = timeout_s
        threading.Thread(target=self._read, name="forkserver-reader", daemon=True).start()

    def _wait_ready(self) -> None:
        """Block until the server has imported what it preloads (the first spawn waits)."""
        with self._cond:
            if not self._cond.wait_for(lambda: self._ready or self._eof, self.timeout_s) or not self._ready:
                from fleet.errors import StartupError

                raise StartupError(f"the agents' fork server did not start (see {self.log})")

    def _read(self) -> None:
        for raw in self.proc.stdout:
            try:
                msg = json.loads(raw)
            except ValueError:
                continue
            with self._cond:
                if msg.get("ready"):
                    self._ready = True
                elif "exit" in msg:
                    proc = self._procs.get(msg["pid"])
                    if proc is None:
                        self._early[msg["pid"]] = msg["exit"]
                    else:
                        proc.ended(msg["exit"])
                elif "error" in msg:
                    self._errors[msg["id"]] = msg["error"]
                elif "id" in msg:
                    self._pids[msg["id"]] = msg["pid"]
                self._cond.notify_all()
        with self._cond:
            self._eof = True
            for proc in self._procs.values():  # the server is gone: so is what it would report
                if proc.returncode is None:
                    proc.ended(-signal.SIGKILL)
            self._cond.notify_all()

    def spawn(self, name: str, module: str, args: list[str], logdir: Path, timeout_s: float = 30.0,
              pipes: bool = False) -> Child:
        """Fork module as a child; with pipes its stdin and stdout are pipes to us (its stderr
        is still its log), else /dev/null and its log."""
        self._wait_ready()
        logdir.mkdir(parents=True, exist_ok=True)
        log = logdir / f"{name}.log"
        with self._cond:
            rid = self._next
            self._next += 1
        req = {"id": rid, "name": name, "module": module, "args": list(args), "log": str(log),
               "env": {EXIT_WITH_PARENT: "1", "PYTHONUNBUFFERED": "1"}, "pipes": pipes}
        from fleet.errors import StartupError

        ours: tuple = ()
        try:
            with self._send_lock:  # a request's pipes go just before its line: one spawn at a time
                if pipes:
                    (in_r, in_w), (out_r, out_w) = os.pipe(), os.pipe()
                    try:
                        socket.send_fds(self._fds, [str(rid).encode()], [in_r, out_w])
                    finally:
                        os.close(in_r)
                        os.close(out_w)
                    ours = (open(in_w, "wb"), open(out_r, "rb"))
                self.proc.stdin.write((json.dumps(req) + "\n").encode())
                self.proc.stdin.flush()
        except OSError as exc:  # the server has died
            for f in ours:
                f.close()
            raise StartupError(f"the fork server is gone ({exc.strerror}; see {self.log})") from None
        with self._cond:
            if (not self._cond.wait_for(lambda: rid in self._pids or rid in self._errors or self._eof, timeout_s)
                    or rid not in self._pids):
                for f in ours:
                    f.close()
                why = self._errors.pop(rid, None)
                raise StartupError(f"the fork server did not start {name}{f': {why}' if why else ''} (see {self.log})")
            pid = self._pids.pop(rid)
            proc = self._procs[pid] = Forked(pid, *ours)
            if pid in self._early:
                proc.ended(self._early.pop(pid))
        return Child(name, proc, log)

    def close(self, timeout_s: float = 10.0) -> None:
        """No more forks; the server leaves once its children have (stop them first)."""
        try:
            self.proc.stdin.close()
        except OSError:
            pass
        self._fds.close()
        try:
            self.proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait()
