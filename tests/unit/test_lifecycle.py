"""Every node's signals (fleet.wire.lifecycle.stop_event): SIGINT and SIGTERM stop it
cleanly; SIGUSR1 prints its threads' stacks and lets it run on."""

import signal
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

NODE = """
import sys
from fleet.wire.lifecycle import stop_event
stop = stop_event()
print("ready", flush=True)
sys.stdin.readline()      # the test says when the stack has been asked for
print("stopped" if stop.wait(30) else "timed out", flush=True)
"""


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_usr1_prints_the_stacks_and_the_node_runs_on_until_stopped(sig):
    p = subprocess.Popen([sys.executable, "-c", NODE], cwd=ROOT, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    try:
        assert p.stdout.readline().strip() == "ready"
        p.send_signal(signal.SIGUSR1)
        # faulthandler writes from the signal handler: the header comes first, then each thread
        assert "most recent call first" in p.stderr.readline() + p.stderr.readline()
        p.stdin.write("\n")
        p.stdin.flush()
        p.send_signal(sig)
        out, _err = p.communicate(timeout=30)
        assert out.strip() == "stopped" and p.returncode == 0
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
