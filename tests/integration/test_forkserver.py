"""The agents' fork server (fleet.run.forkserver): real forked processes, their exits, logs
and signals, and what happens when the supervisor goes away."""

from __future__ import annotations

import json
import os
import select
import signal
import subprocess
import sys
import time

import pytest

from fleet.run.children import ForkServer, spawn, stop_all, wait_logged_line
from tests.integration.conftest import ROOT

pytestmark = pytest.mark.integration


def test_forked_children_run_their_module_report_exits_and_stop_on_sigint(tmp_path):
    server = ForkServer(tmp_path / "logs")
    try:
        ok = server.spawn("ok", "json.tool", ["--help"], tmp_path / "logs")  # runs like python -m json.tool
        bad = server.spawn("bad", "fleet", ["validate", str(tmp_path / "missing.yaml")], tmp_path / "logs")
        assert ok.proc.wait(30) == 0 and bad.proc.wait(30) == 2
        assert "usage" in ok.log.read_text() and "cannot read" in bad.log.read_text()
        # an agent-like child that waits for SIGINT (stop_all signals its group), and one killed
        slow = server.spawn("slow", "fleet", ["agent", "--run", "r", "--id", "a", "--connect", "tcp/127.0.0.1:9",
                                              "--config-timeout", "600"], tmp_path / "logs")
        dead = server.spawn("dead", "fleet", ["agent", "--run", "r", "--id", "b", "--connect", "tcp/127.0.0.1:9",
                                              "--config-timeout", "600"], tmp_path / "logs")
        # its own process session and group (the kernel's autogroup shares the CPU by session)
        assert slow.alive() and os.getsid(slow.pid) == os.getpgid(slow.pid) == slow.pid
        os.kill(dead.pid, signal.SIGKILL)
        assert dead.proc.wait(30) == -signal.SIGKILL
        codes = stop_all([slow], grace_s=20)
        assert codes["slow"] is not None and not slow.alive()
    finally:
        server.close()
    assert server.proc.returncode == 0


def test_a_forked_routers_ready_line_is_read_from_its_log_and_its_early_end_is_seen(tmp_path):
    """A forked child's stdout is its log: the supervisor reads a router's READY line there, and
    a router that ends before it is told at once, not after the deadline."""
    server = ForkServer(tmp_path / "logs")
    try:
        router = server.spawn("router", "fleet", ["router", str(ROOT / "configs" / "quick_circle.yaml"), "--open",
                                                 "--listen", "tcp/127.0.0.1:0"], tmp_path / "logs")
        line = wait_logged_line(router, "READY ", 30)
        assert line is not None and json.loads(line[len("READY "):])[0].startswith("tcp/127.0.0.1:"), router.tail()
        bad = server.spawn("router-bad", "fleet", ["router", str(tmp_path / "missing.yaml"), "--open"], tmp_path / "logs")
        t0 = time.monotonic()
        assert wait_logged_line(bad, "READY ", 30) is None and bad.proc.returncode == 2
        assert time.monotonic() - t0 < 20
        stop_all([router], grace_s=10)
        assert router.proc.returncode is not None
    finally:
        server.close()


def test_a_forked_child_given_pipes_talks_over_them_and_no_later_child_holds_them(tmp_path):
    """The recorder's way: its stdin and stdout are pipes to the supervisor, handed over the
    server's socket. A child forked after it must not hold an end (the recorder finishes when
    its stdin closes): json.tool reads to EOF, so it ends only if ours was the last writer."""
    server = ForkServer(tmp_path / "logs")
    try:
        echo = server.spawn("echo", "json.tool", ["--compact"], tmp_path / "logs", pipes=True)
        later = server.spawn("later", "fleet", ["agent", "--run", "r", "--id", "a", "--connect", "tcp/127.0.0.1:9",
                                                "--config-timeout", "600"], tmp_path / "logs")
        echo.proc.stdin.write(b'{"a": [1, 2]}')
        echo.proc.stdin.close()
        assert echo.proc.stdout.read() == b'{"a":[1,2]}\n'
        assert echo.proc.wait(30) == 0 and later.alive()
        stop_all([later], grace_s=20)
    finally:
        server.close()
    assert server.proc.returncode == 0


def test_a_request_for_pipes_that_came_without_them_is_refused_not_forked(tmp_path):
    (tmp_path / "logs").mkdir()
    server = subprocess.Popen([sys.executable, "-m", "fleet.run.forkserver"], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=ROOT)
    assert json.loads(server.stdout.readline())["ready"]
    req = {"id": 7, "module": "json.tool", "args": [], "log": str(tmp_path / "logs" / "x.log"), "pipes": True}
    server.stdin.write((json.dumps(req) + "\n").encode())
    server.stdin.flush()
    assert json.loads(server.stdout.readline()) == {"id": 7, "error": "no pipes came with the request"}
    server.stdin.close()
    assert server.wait(30) == 0 and not (tmp_path / "logs" / "x.log").exists()


@pytest.mark.slow
def test_when_the_supervisor_dies_the_server_and_its_children_leave(tmp_path):
    """A parent process that holds a fork server and one forked child is SIGKILLed: the server
    stops the child (SIGINT to its group) and leaves; nothing is left behind."""
    code = f"""
import json, sys, time
sys.path.insert(0, {str(ROOT)!r})
from pathlib import Path
from fleet.run.children import ForkServer
s = ForkServer(Path({str(tmp_path)!r}) / "logs")
c = s.spawn("a", "fleet", ["agent", "--run", "r", "--id", "a", "--connect", "tcp/127.0.0.1:9",
                           "--config-timeout", "600"], Path({str(tmp_path)!r}) / "logs")
print(json.dumps({{"server": s.proc.pid, "child": c.pid}}), flush=True)
sys.stdin.read()  # hold them until killed
"""
    parent = subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                              cwd=ROOT)
    pids = json.loads(parent.stdout.readline())
    # a pidfd turns readable when its process exits: wait on that, with a deadline
    fds = {name: os.pidfd_open(pid) for name, pid in pids.items()}
    parent.kill()
    parent.wait()
    poller = select.poll()
    for fd in fds.values():
        poller.register(fd, select.POLLIN)
    exited: set[int] = set()
    end = time.monotonic() + 30
    while len(exited) < len(fds) and (left := end - time.monotonic()) > 0:
        exited |= {fd for fd, _ev in poller.poll(left * 1000)}
    for fd in fds.values():
        os.close(fd)
    assert exited == set(fds.values()), {name: fd in exited for name, fd in fds.items()}


def test_a_server_whose_reader_is_gone_keeps_reaping_and_leaves_cleanly(tmp_path):
    """The supervisor stops reading (it died, its end of the pipe closed): reporting a fork or an
    exit meets EPIPE. The server must not die of it (its children would go unreaped); it goes on
    forking and reaping, and leaves with 0 once stdin closes."""
    (tmp_path / "logs").mkdir()
    server = subprocess.Popen([sys.executable, "-m", "fleet.run.forkserver"], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=ROOT)
    assert json.loads(server.stdout.readline())["ready"]
    server.stdout.close()  # nobody reads from here on
    for k in range(3):
        req = {"id": k, "module": "json.tool", "args": ["--help"], "log": str(tmp_path / "logs" / f"{k}.log")}
        server.stdin.write((json.dumps(req) + "\n").encode())
        server.stdin.flush()
    server.stdin.close()
    assert server.wait(30) == 0
    err = server.stderr.read().decode()
    assert "Traceback" not in err, err
    assert all("usage" in (tmp_path / "logs" / f"{k}.log").read_text() for k in range(3))


def test_every_spawned_child_leads_a_process_session_of_its_own(tmp_path):
    child = spawn("sleeper", [sys.executable, "-c", "import sys; sys.stdin.read()"], tmp_path / "logs", stdin_pipe=True)
    try:
        assert os.getsid(child.pid) == os.getpgid(child.pid) == child.pid != os.getsid(0)
    finally:
        child.proc.stdin.close()
        assert child.proc.wait(30) == 0


def test_a_child_that_outstays_its_grace_leaves_its_stacks_in_its_log_before_it_is_killed(tmp_path):
    code = ("import faulthandler, signal, sys\n"
            "signal.signal(signal.SIGINT, signal.SIG_IGN)\n"
            "faulthandler.register(signal.SIGUSR1, all_threads=True)\n"
            "print('up', flush=True)\n"
            "def stuck_here():\n    sys.stdin.read()\n"
            "stuck_here()\n")
    child = spawn("stuck", [sys.executable, "-c", code], tmp_path / "logs", stdout_pipe=True, stdin_pipe=True)
    assert child.proc.stdout.readline() == b"up\n"  # its handlers are in place
    codes = stop_all([child], grace_s=0.5)
    assert codes["stuck"] == -signal.SIGKILL
    assert "in stuck_here" in child.log.read_text(), child.log.read_text()
