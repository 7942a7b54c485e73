"""A fork server for a run's processes (agents, tracker, routers, recorder): their imports paid once, each a fork of a warm process.

Every agent process imports numpy, pydantic, zenoh and fleet's models (~0.3 s of CPU each),
which made start-up grow by ~0.15 s a robot on 2 cores. The server (``python -m
fleet.run.forkserver``, started by the supervisor as a plain subprocess) imports them once,
*before any Zenoh session exists anywhere in it* (ZENOH.md: never fork after opening one), and
forks one child per request. A child leads a process session of its own, and so a process group
(the server reports its pid only once the child has said so, so a signal to the group can never
miss it; a session of its own for the kernel's autogroup: fleet.run.children), points stdin at
/dev/null and stdout/stderr at its log file, and runs the module as ``python -m`` would, so
it is the same agent as before, with its own process, pid and Zenoh session. Pages are
shared copy-on-write.

Protocol, JSON lines. In on stdin: {"id", "module", "args", "log", "env", "pipes"}; with "pipes"
the child's stdin and stdout come first over the socket whose fd is FLEET_FORK_SOCKET (SCM_RIGHTS,
the request's id as the data). Out on stdout: {"id", "pid"} once forked, {"id", "error"} if it
could not be, {"pid", "exit"} when it ends (exit as Popen.returncode: negative for
a signal). When stdin closes, the server forks no more and leaves once its children have
ended. With FLEET_EXIT_WITH_PARENT=1 it SIGINTs its children's groups if the supervisor dies;
the children watch the server in turn.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import sys
import threading

# what the run's processes import (not their __main__: it runs)
PRELOAD = ("numpy", "pydantic", "zenoh", "fleet.cli.main", "fleet.cli.net", "agents.node", "agents.main",
           "tracker_sim.node", "tracker_sim.worlds.sim", "fleet.run.router",
           "fleet.run.recorder.process")


def _child(req: dict, ready: int, pipes: list[int]) -> None:
    """In the forked child: become the requested module's process; never returns. pipes: its
    stdin and stdout, handed over by the supervisor (else /dev/null and the log)."""
    code = 1
    try:
        os.setsid()  # a session and a group of its own; then the server may report the pid
        os.write(ready, b"s")
        os.close(ready)
        log = os.open(req["log"], os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
        stdin, stdout = pipes if pipes else (os.open(os.devnull, os.O_RDONLY), log)
        os.dup2(stdin, 0)
        os.dup2(stdout, 1)
        os.dup2(log, 2)
        for fd in {stdin, stdout, log}:
            os.close(fd)
        if _FDS is not None:
            _FDS.close()
        # fresh stream objects: the server's may have been locked by its other thread at the fork
        sys.stdin = open(0, "r", closefd=False)
        sys.stdout = open(1, "w", buffering=1, closefd=False)
        sys.stderr = open(2, "w", buffering=1, closefd=False)
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGCHLD, signal.SIGPIPE):
            signal.signal(sig, signal.default_int_handler if sig == signal.SIGINT else signal.SIG_DFL)
        os.environ.update(req.get("env", {}))
        _name(req.get("name") or req["module"])
        import runpy

        sys.argv = [req["module"], *req["args"]]
        try:
            runpy.run_module(req["module"], run_name="__main__", alter_sys=True)
            code = 0
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    except BaseException:  # noqa: BLE001 - report and leave, never return into the server
        import traceback

        traceback.print_exc()
    finally:
        try:
            sys.stdout.flush()
            sys.stderr.flush()
        finally:
            os._exit(code)


def _name(name: str) -> None:
    """The process's name (ps -o comm, top) as the supervisor calls it: every child shares the
    server's command line, so this is how one tells agent-r3 from agent-r4 (pids.json too)."""
    try:
        import ctypes

        ctypes.CDLL(None).prctl(15, name.encode()[:15], 0, 0, 0)  # PR_SET_NAME
    except (OSError, AttributeError):
        pass


_FDS = None  # the socket the supervisor hands a child's pipes over (children.ForkServer)


def _pipes(req: dict) -> list[int]:
    """The two fds (stdin, stdout) the supervisor sent for this request; [] if none came."""
    if _FDS is None:
        return []
    try:
        data, fds, _flags, _addr = socket.recv_fds(_FDS, 64, 2)
    except OSError:
        return []
    if data != str(req.get("id")).encode() or len(fds) != 2:
        for fd in fds:
            os.close(fd)
        return []
    return fds


class Server:
    def __init__(self):
        self.lock = threading.Lock()
        self.changed = threading.Condition(self.lock)
        self.children: set[int] = set()
        self.closing = False
        self.deaf = False  # the supervisor stopped reading (it died): keep reaping, stop reporting

    def say(self, obj: dict) -> None:
        with self.lock:
            if self.deaf:
                return
            try:
                sys.stdout.write(json.dumps(obj) + "\n")
                sys.stdout.flush()
            except OSError:  # EPIPE: nobody reads; a dead reaper would leave zombies and an orphan server
                self.deaf = True
                sys.stdout = open(os.devnull, "w")  # so the interpreter's last flush cannot raise it again

    def reap(self) -> None:
        """Report every child's end; leave once stdin has closed and none is left."""
        while True:
            with self.changed:
                while not self.children and not self.closing:
                    self.changed.wait()
                if not self.children and self.closing:
                    return
            try:
                pid, status = os.waitpid(-1, 0)
            except ChildProcessError:  # none left after all (reaped elsewhere): forget them
                with self.changed:
                    self.children.clear()
                continue
            with self.changed:
                self.children.discard(pid)
            self.say({"pid": pid, "exit": os.waitstatus_to_exitcode(status)})

    def stop_children(self) -> None:
        for pid in list(self.children):
            try:
                os.killpg(pid, signal.SIGINT)
            except (ProcessLookupError, PermissionError):
                pass

    def serve(self, lines) -> None:
        for line in lines:
            try:
                req = json.loads(line)
            except ValueError:
                continue
            pipes = _pipes(req) if req.get("pipes") else []
            if req.get("pipes") and not pipes:
                self.say({"id": req.get("id"), "error": "no pipes came with the request"})
                continue
            with self.changed:  # fork under the lock: the reaper never holds it while waiting
                said, ready = os.pipe()
                pid = os.fork()
                if pid == 0:
                    os.close(said)
                    _child(req, ready, pipes)
                os.close(ready)
                for fd in pipes:  # the child's now: no later child may hold an end of them
                    os.close(fd)
                try:  # the child's group exists before its pid is reported: a killpg(pid) may follow at once
                    os.read(said, 1)  # b"" if it died first: the reaper reports its exit
                finally:
                    os.close(said)
                self.children.add(pid)
                self.changed.notify_all()
            self.say({"id": req.get("id"), "pid": pid})
        with self.changed:
            self.closing = True
            self.changed.notify_all()


def main() -> int:
    import importlib

    for mod in PRELOAD:
        importlib.import_module(mod)
    from fleet.run.children import FORK_SOCKET, PRELOAD_LAW

    law = os.environ.pop(PRELOAD_LAW, None)  # the run's custom law, set by children.ForkServer
    if law:
        from fleet.control.custom import load_module

        try:
            load_module(*json.loads(law))
        except Exception as exc:  # noqa: BLE001 - each agent imports it again and says why, one line
            print(f"forkserver: custom law not preloaded: {exc}", file=sys.stderr, flush=True)
    global _FDS
    fd = os.environ.pop(FORK_SOCKET, None)
    if fd is not None:
        _FDS = socket.socket(fileno=int(fd))
    server = Server()
    reaper = threading.Thread(target=server.reap, name="reaper", daemon=True)
    reaper.start()
    if os.environ.get("FLEET_EXIT_WITH_PARENT") == "1":
        parent = os.getppid()

        def watch():
            ev = threading.Event()
            while not ev.wait(0.2):
                if os.getppid() != parent:  # the supervisor is gone: so are we, children first
                    server.stop_children()
                    return

        threading.Thread(target=watch, name="parent-watch", daemon=True).start()
    server.say({"ready": True, "preloaded": list(PRELOAD)})
    server.serve(sys.stdin)
    reaper.join()
    return 0


if __name__ == "__main__":
    sys.exit(main())
