"""The bare loop's tracker: python -m bench.loop.tracker EP N TICKS [--cpu].

Each tick it puts a pose-sized payload on 3 keys a robot (pose, position, truth) and waits for
one answer from each of the N agents. Prints "ticks/s p50-tick-seconds" after TICKS ticks; with
--cpu it prints "start", waits for a line on stdin, runs the ticks and prints "cpu-s wall-s",
then waits for another line (bench.roles samples the other processes around it).
"""

from __future__ import annotations

import argparse
import threading
import time

import zenoh

from bench.loop import client

POSE = b'{"ver":1,"seq":1,"t":0.05,"x":0.1,"y":0.2,"theta":0.3,"cov":[0,0,0,0,0,0,0,0,0]}'


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("ep")
    ap.add_argument("n", type=int)
    ap.add_argument("ticks", type=int)
    ap.add_argument("--cpu", action="store_true")
    a = ap.parse_args(argv)
    with zenoh.open(client(a.ep)) as s:
        pubs = [s.declare_publisher(f"loop/r{i}/{k}") for i in range(a.n) for k in ("pose", "position", "truth")]
        got = [0]
        cv = threading.Condition()

        def reply(_smp):
            with cv:
                got[0] += 1
                cv.notify()

        sub = s.declare_subscriber("loop/*/cmd", reply)  # noqa: F841 - held for the session
        while not all(p.matching_status.matching for p in pubs[::3]):
            time.sleep(0.01)  # each agent's subscriber is in place: a state, polled

        def tick():  # every robot's messages out, then every answer in
            with cv:
                got[0] = 0
            for p in pubs:
                p.put(POSE)
            with cv:
                cv.wait_for(lambda: got[0] >= a.n, 5)

        if a.cpu:
            print("start", flush=True)
            input()
            c0, w0 = time.process_time(), time.perf_counter()
            for _ in range(a.ticks):
                tick()
            print(time.process_time() - c0, time.perf_counter() - w0, flush=True)
            input()
            return
        per = []
        for _ in range(a.ticks):
            t0 = time.perf_counter()
            tick()
            per.append(time.perf_counter() - t0)
        per.sort()
        print(a.ticks / sum(per), per[len(per) // 2], flush=True)


if __name__ == "__main__":
    main()
