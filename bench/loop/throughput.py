"""One publisher to one subscriber through the router: python -m bench.loop.throughput EP COUNT sub|pub.

sub: "ready" once subscribed; on a line from stdin it starts the clock and prints messages per
second once COUNT have arrived. pub: puts COUNT pose-sized messages once matched, then waits
for stdin to close.
"""

from __future__ import annotations

import sys
import threading
import time

import zenoh

from bench.loop import client

PAYLOAD = b'{"ver":1,"seq":1,"t":0.05,"x":0.1,"y":0.2}'


def main(argv=None) -> None:
    ep, count, role = argv or sys.argv[1:]
    count = int(count)
    with zenoh.open(client(ep)) as s:
        if role == "sub":
            n = [0]
            done = threading.Event()

            def cb(_smp):
                n[0] += 1
                if n[0] == count:
                    done.set()

            sub = s.declare_subscriber("tp/x", cb)  # noqa: F841 - held for the session
            print("ready", flush=True)
            sys.stdin.readline()
            t0 = time.perf_counter()
            done.wait(60)
            print(count / (time.perf_counter() - t0), flush=True)
        else:
            pub = s.declare_publisher("tp/x", congestion_control=zenoh.CongestionControl.BLOCK)
            while not pub.matching_status.matching:
                time.sleep(0.01)  # the subscriber is in place: a state, polled
            for _ in range(count):
                pub.put(PAYLOAD)
            sys.stdin.readline()


if __name__ == "__main__":
    main()
