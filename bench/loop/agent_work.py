"""The bare agent doing fleet's agent work: python -m bench.loop.agent_work EP N I.

In its callback: robot r<I+1>'s view of N - 1 neighbours (the bare tracker's real payload)
decoded with its model, the estimator, law (19), a Cmd encoded and put; none of the node around
it (no lock of the node's, timers, tokens, counts or events). "ready" once subscribed; runs
until stdin closes.
"""

from __future__ import annotations

import sys
import threading

import zenoh

from agents.estimator import VisualEstimator, samples_for
from agents.policy import decide
from bench.common import config
from bench.loop import client
from fleet.config_io import parse_experiment
from fleet.wire import keys
from fleet.wire.messages import Cmd, View, agent_config_for, decode, encode, view_bytes


def main(argv=None) -> None:
    ep, n, i = argv or sys.argv[1:]
    i, rid = int(i), f"r{int(i) + 1}"
    cfg = agent_config_for(parse_experiment(config(int(n), "complete", "lockstep", 20.0, True, 10, "view")), "loop", rid)
    est = VisualEstimator(cfg.neighbours, cfg.derivative_window_s, cfg.stale_s,
                          keep=samples_for(cfg.derivative_window_s, cfg.stale_s, cfg.pose_hz))
    limit, lock, seq = view_bytes(len(cfg.neighbours)), threading.Lock(), [0]
    with zenoh.open(client(ep)) as s:
        pub = s.declare_publisher(f"loop/r{i}/cmd")

        def answer(smp):
            with lock:
                seq[0] += 1
                try:
                    v = decode(View, smp.payload.to_bytes(), limit)
                    for seen in v.seen:
                        track = est.tracks.get(seen.id)
                        if track is not None:
                            track.add_finite(v.t, seen.x, seen.y)
                    est.add_own(v.t, v.x, v.y, v.theta)
                    meas, _ = est.measure(v.t, 0.0, rates=False)
                    d = decide(cfg, meas, 0.0)
                    cmd = Cmd(t=v.t, seq=v.seq, v=d.v, omega=d.omega)
                except Exception as exc:  # said, and answered anyway: the loop must not wait for a timeout
                    print(f"{rid}: {type(exc).__name__}: {exc}", file=sys.stderr, flush=True)
                    cmd = Cmd(t=0.0, seq=seq[0], v=0.0, omega=0.0)
                pub.put(encode(cmd))

        sub = s.declare_subscriber(keys.view("loop", rid), answer)  # noqa: F841 - held for the session
        print("ready", flush=True)
        sys.stdin.read()


if __name__ == "__main__":
    main()
