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


ASLEEP = """
import signal, sys, threading
from fleet.wire.lifecycle import stop_event
from tests.waiting import poll
stop = stop_event()
main = threading.main_thread()


def asleep() -> bool:  # the main thread is in the event's wait and the kernel has it sleeping there
    frame = sys._current_frames().get(main.ident)
    if frame is None or frame.f_code.co_name != "wait" or frame.f_back.f_code.co_name != "wait":
        return False
    with open(f"/proc/self/task/{main.native_id}/stat") as f:
        return f.read().rsplit(")", 1)[1].split()[0] == "S"


def other():
    # once the main thread sleeps in its untimed wait, SIGINT to this thread: the kernel may hand
    # a process's signal to any thread that does not block it (zenoh's do not)
    poll(asleep, 10, every_s=0.01)
    signal.pthread_kill(threading.get_ident(), signal.SIGINT)
    threading.Event().wait(30)


threading.Thread(target=other, daemon=True).start()
print("stopped" if stop.wait(TIMEOUT) else "timed out", flush=True)
"""


@pytest.mark.parametrize("timeout", [None, 60.0])
def test_a_stop_signal_taken_by_another_thread_still_wakes_a_long_wait(timeout):
    code = ASLEEP.replace("TIMEOUT", repr(timeout))
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=30)
    assert done.returncode == 0 and done.stdout.strip() == "stopped", done.stdout + done.stderr
