"""The bare supervisor doing the observer's work: python -m bench.loop.observer_work EP N.

In its callback, every truth through the progress (the live criterion) and the viewer's frames,
the fused poses from zenoh rings as the observer takes them; no queue, thread, events or console
around it. "ready" once subscribed; runs until stdin closes.
"""

from __future__ import annotations

import sys
import threading

import zenoh

from bench.common import config
from bench.loop import client
from fleet.config_io import parse_experiment
from fleet.run.progress import Progress
from fleet.view.scan import scan_number
from fleet.view.viewer import Viewer, spec_for
from fleet.wire import keys


def main(argv=None) -> None:
    ep, n = argv or sys.argv[1:]
    exp = parse_experiment(config(int(n), "complete", "lockstep", 20.0, True, 10, "view"))
    prog = Progress(exp, "loop")
    prog.tolerances  # measured before the loop starts, as the supervisor does while processes start
    viewer = Viewer(spec_for(exp, prog.sample_series), None, 0, sink=lambda i, b, ns: None)
    with zenoh.open(client(ep)) as s:
        rings = {rid: (keys.view("loop", rid), s.declare_subscriber(keys.view("loop", rid), zenoh.handlers.RingChannel(8)))
                 for rid in prog.ids}
        latest = {}

        def estimates(t=None):
            for rid, (key, ring) in rings.items():
                while (smp := ring.try_recv()) is not None:
                    latest[rid] = (key, "view", smp.payload.to_bytes())
            return dict(latest)

        prog.estimates = viewer.estimates = estimates
        lock = threading.Lock()

        def on_truth(smp):
            key, data = str(smp.key_expr), smp.payload.to_bytes()
            t = scan_number(data)
            with lock:
                prog.on_message(key, data, t)
                viewer.on_truth(prog.parsed(key).robot, data, round(t * 1e9))

        sub = s.declare_subscriber(keys.all_robots("loop", "truth"), on_truth)  # noqa: F841
        print("ready", flush=True)
        sys.stdin.read()


if __name__ == "__main__":
    main()
