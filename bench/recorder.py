"""The recorder process alone: python -m bench.recorder [--robots 5 50] [--hz 20] [--seconds 10].

A router, the real recorder process (python -m fleet.run.recorder) and one publisher process
that sends what a run records each tick (pose, position, truth and cmd of every robot, and the
clock) at the given rate. Prints, per case: what was sent and recorded, the ticks booked, the
recorder's CPU per message and its share of a core (/proc, user + system), and the
recorder's largest backlog. "Nothing dropped" is sent == recorded. Beside each case, the bare
subscriber: the same subscription with each sample taken into Python and dropped, the floor
under any recorder written in Python on zenoh.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import zenoh

from bench.roles import cpu_s
from bench.run import table
from fleet.wire import transport

ROOT = Path(__file__).resolve().parents[1]
RUN = "benchrec"

PUBLISHER = """
import sys, time, zenoh
from bench.run import _mix
from fleet.wire import keys, transport
from fleet.wire.messages import Clock, encode
ids, hz, ticks = {ids!r}, {hz!r}, {ticks!r}
per = 4 * len(ids)
msgs = _mix(ids, {run!r}, ticks)
with zenoh.open(transport.client_config(["{ep}"])) as s:
    pubs = {{k: s.declare_publisher(k, congestion_control=zenoh.CongestionControl.BLOCK) for k, _ in msgs[:per]}}
    clock = s.declare_publisher(keys.clock({run!r}), congestion_control=zenoh.CongestionControl.BLOCK)
    while not clock.matching_status.matching:
        time.sleep(0.01)  # the recorder subscribed before we were started: a poll with no deadline to miss
    print("ready", flush=True)
    sys.stdin.readline()
    start = time.monotonic()
    for k in range(ticks):
        for key, payload in msgs[k * per:(k + 1) * per]:
            pubs[key].put(payload)
        clock.put(encode(Clock(seq=k, t=k / 20)))
        if hz:
            time.sleep(max(0.0, start + (k + 1) / hz - time.monotonic()))  # a schedule, not a wait for state
    print(ticks * (per + 1), time.monotonic() - start, flush=True)
    sys.stdin.readline()
"""


# The floor of any recorder in Python on zenoh: the same subscription and channel, each sample
# taken into Python as the recorder takes it (key, bytes, source stamp) and then dropped. It
# speaks the recorder's protocol on its pipes, so case() measures it the same way.
BARE = """
import json, sys, threading, zenoh
from bench.loop.floor import take_all
from fleet.wire import keys, transport
sys.stdin.buffer.readline()
with zenoh.open(transport.client_config(["{ep}"])) as s:
    sub = s.declare_subscriber(keys.everything({run!r}), zenoh.handlers.FifoChannel(1 << 16))
    print(json.dumps({{"ready": True}}), flush=True)
    got = [0]
    threading.Thread(target=take_all, args=(sub, got), daemon=True).start()
    done = threading.Event()
    threading.Thread(target=lambda: (sys.stdin.buffer.read(1), done.set()), daemon=True).start()
    while not done.wait(0.02):
        print(json.dumps({{"received": got[0]}}), flush=True)
    print(json.dumps({{"final": True, "received": got[0], "ticks": None, "max_backlog": None}}), flush=True)
"""


def case(n: int, hz: float, seconds: float, bare: bool = False) -> tuple:
    ticks = int(hz * seconds) if hz else 2000
    sock = f"unixsock-stream//tmp/fleet-bench-recp-{time.time_ns()}.sock"
    ids = [f"r{i + 1}" for i in range(n)]
    with tempfile.TemporaryDirectory() as d, zenoh.open(transport.router_config([sock])):
        argv = (["-c", BARE.format(ep=sock, run=RUN)] if bare else
                ["-m", "fleet.run.recorder", f"--run={RUN}", f"--connect={sock}", f"--out={Path(d) / 'r.mcap'}"])
        rec = subprocess.Popen([sys.executable, *argv], stdin=subprocess.PIPE, stdout=subprocess.PIPE, cwd=ROOT)
        head = {"metadata": {"json": "{}", "version": "bench"}, "attachment": None, "start_ns": time.time_ns(),
                "max_t": ticks / 20 + 1, "last_seq": ticks + 1}
        rec.stdin.write((json.dumps(head) + "\n").encode())
        rec.stdin.flush()
        assert json.loads(rec.stdout.readline()).get("ready")
        pub = subprocess.Popen([sys.executable, "-c", PUBLISHER.format(ids=ids, hz=hz, ticks=ticks, run=RUN, ep=sock)],
                               stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, cwd=ROOT)
        assert pub.stdout.readline().strip() == "ready"
        c0 = cpu_s(rec.pid)
        pub.stdin.write("go\n")
        pub.stdin.flush()
        sent, wall = pub.stdout.readline().split()
        sent, wall = int(sent), float(wall)
        # the recorder says what it has written on its status lines: wait for all, with a deadline
        end = time.monotonic() + 60
        state = {}
        while time.monotonic() < end:
            state = json.loads(rec.stdout.readline())
            if state.get("received", 0) >= sent:
                break
        c1 = cpu_s(rec.pid)
        rec.stdin.write(b"C")
        rec.stdin.close()
        final = {}
        for line in rec.stdout:
            msg = json.loads(line)
            if msg.get("final"):
                final = msg
        rec.wait(30)
        pub.stdin.write("done\n")
        pub.stdin.close()
        pub.wait(30)
    cpu = c1 - c0
    return ("bare subscriber" if bare else "recorder", n, f"{hz:g}" if hz else "as fast", sent, final.get("received"), final.get("ticks"), f"{sent / wall:.0f}",
            f"{1e6 * cpu / max(1, final.get('received') or 1):.1f}", f"{100 * cpu / wall:.0f} %",
            final.get("max_backlog"))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", nargs="*", type=int, default=[5, 20, 50])
    ap.add_argument("--hz", nargs="*", type=float, default=[20.0, 0.0], help="tick rates; 0: as fast as it goes")
    ap.add_argument("--seconds", type=float, default=10.0)
    args = ap.parse_args()
    rows = [case(n, hz, args.seconds, bare) for hz in args.hz for n in args.robots for bare in (False, True)]
    table("the recorder process alone (pose, position, truth, cmd a robot and the clock, a tick), and beside it "
          "the bare subscriber (the same samples taken into Python and dropped)",
          ["process", "robots", "ticks/s", "sent", "recorded", "ticks booked", "msg/s", "CPU us/msg", "CPU of a core",
           "max backlog"], rows)


if __name__ == "__main__":
    main()
