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


HELD = """
import signal, threading
from fleet.wire.lifecycle import stop_event
stop = stop_event()
with stop._cond:  # where a signal can land: inside the event's own wait, its lock held
    signal.getsignal(signal.SIGTERM)(signal.SIGTERM, None)
    print("handler returned", flush=True)
print("stopped" if stop.wait(10) else "not stopped", flush=True)
"""


def test_a_stop_signal_landing_inside_the_events_own_wait_does_not_hang_the_node():
    """A signal handler runs in the main thread between two bytecodes; one that set the event
    itself would wait for ever for the lock that very thread holds."""
    p = subprocess.run([sys.executable, "-c", HELD], cwd=ROOT, capture_output=True, text=True, timeout=30)
    assert p.stdout.split("\n")[:2] == ["handler returned", "stopped"], p.stdout + p.stderr
