"""The bare loop's agent: python -m bench.loop.agent EP I callback|queue|recv.

Answers each pose of robot I with a fixed command: from zenoh's callback, from a thread fed by a
queue, or from a thread blocked on the subscriber's FIFO channel. "ready" once subscribed; runs
until stdin closes.
"""

from __future__ import annotations

import queue
import sys
import threading

import zenoh

from bench.loop import client

ANSWER = b'{"ver":1,"seq":1,"t":0.05,"v":0.2,"omega":0.1}'


def main(argv=None) -> None:
    ep, i, how = argv or sys.argv[1:]
    with zenoh.open(client(ep)) as s:
        pub = s.declare_publisher(f"loop/r{i}/cmd")
        key = f"loop/r{i}/pose"
        if how == "callback":
            sub = s.declare_subscriber(key, lambda smp: pub.put(ANSWER))
        elif how == "queue":
            q = queue.SimpleQueue()
            sub = s.declare_subscriber(key, lambda smp: q.put(smp.payload.to_bytes()))
            threading.Thread(target=lambda: [pub.put(ANSWER) for _ in iter(q.get, None)], daemon=True).start()
        else:
            sub = s.declare_subscriber(key)
            threading.Thread(target=lambda: [pub.put(ANSWER) for _ in sub], daemon=True).start()
        print("ready", flush=True)
        sys.stdin.read()
        sub.undeclare()


if __name__ == "__main__":
    main()
