"""The bare tracker doing fleet's tracker work: python -m bench.loop.tracker_work EP N TICKS HZ.

Its core stepped and each tick's views and truth encoded and put by the tracker's own code
(TrackerNode.publish_tick, transport view), each command decoded with its model and applied in
the callback; none of the node's clock around it (no liveliness, link or recorder checks,
counts, events). HZ 0: lockstep, the last answer of a tick wakes the loop; else real time, a
tick every 1/HZ s of wall time, and the answers to tick k not in when tick k + 1 starts are
missed (those that come after it late), as fleet counts them. Prints "start", waits for a line
on stdin, runs, prints "cpu-s wall-s missed late", waits for another line.
"""

from __future__ import annotations

import sys
import threading
import time

import zenoh

from bench.common import config
from bench.loop import client
from fleet.config_io import parse_experiment
from fleet.wire.messages import Cmd, decode
from tracker_sim.node import TrackerNode


def main(argv=None) -> None:
    ep, n, ticks, hz = argv or sys.argv[1:]
    n, ticks, hz = int(n), int(ticks), float(hz)
    exp = parse_experiment(config(n, "complete", "lockstep", 20.0, True, ticks + 10, "view"))
    with zenoh.open(client(ep)) as s:
        node = TrackerNode(s, exp, "loop", threading.Event(), log=lambda m: None)
        c = node.core
        lock, done, got = threading.Lock(), threading.Event(), [0]
        rid_of = {f"loop/r{i}/cmd": f"r{i + 1}" for i in range(n)}
        answered, missed, late = set(), [0], [0]

        def reply(smp):
            rid, cmd = rid_of[str(smp.key_expr)], decode(Cmd, smp.payload.to_bytes())
            with lock:
                if hz and cmd.seq != c.tick:
                    late[0] += 1
                    return
                c.set_command(rid, cmd.v, cmd.omega, c.t)
                answered.add(rid)
                got[0] += 1
                if got[0] >= n:
                    done.set()

        sub = s.declare_subscriber("loop/*/cmd", reply)  # noqa: F841 - held for the session
        while not all(p.matching_status.matching for pubs in node.pubs.values() for p in pubs):
            time.sleep(0.01)  # every agent's subscriber is in place: a state, polled

        def tick():
            with lock:
                got[0] = 0
                done.clear()
                node.publish_tick()
            done.wait(5)
            with lock:
                c.step()

        print("start", flush=True)
        input()
        c0, w0 = time.process_time(), time.perf_counter()
        if not hz:
            for _ in range(ticks):
                tick()
        else:
            with lock:
                node.publish_tick()
            for k in range(1, ticks):
                time.sleep(max(0.0, w0 + k / hz - time.perf_counter()))  # the wall clock's schedule
                with lock:
                    missed[0] += n - len(answered)
                    answered.clear()
                    c.step()
                    node.publish_tick()
        print(time.process_time() - c0, time.perf_counter() - w0, missed[0], late[0], flush=True)
        input()
        node.close()


if __name__ == "__main__":
    main()
