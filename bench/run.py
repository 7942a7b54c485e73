"""Benchmarks: python -m bench.run [tracker|latency|agent|recorder|analyze|all]. Prints tables.

tracker   tracker core cost per tick (physics, camera, odometry, EKF, message encoding) vs robots
latency   pose published -> command received, through a real router, echo client (p50, p99)
agent     agent cost per control tick (estimate + law) vs neighbours
recorder  recorder throughput and loss with N robots publishing at the pose rate through a router
analyze   fleet analyze time on a long recording
"""

from __future__ import annotations

import argparse
import json
import platform
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def table(title, header, rows):
    print(f"\n{title}")
    widths = [max(len(str(h)), *(len(str(r[i])) for r in rows)) for i, h in enumerate(header)]
    print("  ".join(str(h).rjust(w) for h, w in zip(header, widths)))
    for r in rows:
        print("  ".join(str(c).rjust(w) for c, w in zip(r, widths)))


def experiment(n, **over):
    from fleet.config_io import parse_experiment

    side = max(2.0, 0.5 * np.sqrt(n))
    d = {"name": "bench", "seed": 1, "duration_s": 10.0,
         "robots": {"count": n, "random": {"area": [-side, side, -side, side], "min_separation": 0.4}},
         "topology": "complete" if n <= 50 else "ring",
         "law": {"name": "circular-vision", "kappa": 0.05, "omega0": 0.2}}
    d.update(over)
    return parse_experiment(d)


def bench_tracker():
    from fleet.wire.messages import Pose, Position, Truth, encode
    from tracker_sim.core import TrackerCore

    rows = []
    for n in (5, 20, 50, 100):
        core = TrackerCore(experiment(n))
        for rid in core.ids:
            core.set_command(rid, 0.2, 0.1, 0.0)
        ticks = 100
        t0 = time.perf_counter()
        for _ in range(ticks):
            for rid in core.ids:
                core.set_command(rid, 0.2, 0.1, core.t)
            core.step()
            for rid in core.ids:
                e = core.estimate(rid)
                x, y, th, v, om = core.truth(rid)
                encode(Position(seq=core.tick, t=core.t, x=e.x, y=e.y))
                encode(Pose(seq=core.tick, t=core.t, x=e.x, y=e.y, theta=e.theta, cov=list(e.cov)))
                encode(Truth(t=core.t, x=x, y=y, theta=th, v=v, omega=om))
        per_tick = (time.perf_counter() - t0) / ticks
        rows.append((n, f"{per_tick * 1e3:.2f}", f"{1 / per_tick:.0f}", "yes" if per_tick < 0.05 else "no"))
    table("tracker core cost per tick (5 physics substeps, 30 Hz camera, EKF per robot, 3 messages/robot)",
          ["robots", "ms/tick", "max tick rate [Hz]", "keeps 20 Hz"], rows)


def bench_latency():
    import zenoh

    from fleet.wire import transport

    sock = f"unixsock-stream//tmp/fleet-bench-{time.time_ns()}.sock"
    tcp = None
    results = []
    router = subprocess.Popen([sys.executable, "-c", f"""
import json, sys, zenoh
from fleet.wire import transport
cfg = transport.router_config(["tcp/127.0.0.1:0", "{sock}"])
cfg.insert_json5("adminspace", json.dumps({{"enabled": True, "permissions": {{"read": True, "write": False}}}}))
with zenoh.open(cfg) as s:
    from fleet.run.router import locators
    print(json.dumps(locators(s)), flush=True)
    sys.stdin.read()
"""], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        locs = json.loads(router.stdout.readline())
        tcp = next(loc for loc in locs if loc.startswith("tcp/"))
        echo = subprocess.Popen([sys.executable, "-c", f"""
import sys, zenoh
from fleet.wire import transport
with zenoh.open(transport.client_config(["{tcp}"])) as s:
    pub = s.declare_publisher("bench/cmd", congestion_control=zenoh.CongestionControl.BLOCK)
    sub = s.declare_subscriber("bench/pose", lambda smp: pub.put(smp.payload))
    print("ready", flush=True)
    sys.stdin.read()
"""], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        echo.stdout.readline()
        with zenoh.open(transport.client_config([tcp])) as s:
            got = threading.Event()
            stamps = []
            sub = s.declare_subscriber("bench/cmd", lambda smp: (stamps.append(time.perf_counter()), got.set()))
            pub = s.declare_publisher("bench/pose", congestion_control=zenoh.CongestionControl.BLOCK)
            while not pub.matching_status.matching:
                time.sleep(0.01)
            payload = b'{"ver":1,"seq":1,"t":0.05,"x":0.1,"y":0.2,"theta":0.3,"cov":[0,0,0,0,0,0,0,0,0]}'
            lat = []
            for k in range(2000):
                got.clear()
                t0 = time.perf_counter()
                pub.put(payload)
                if got.wait(1.0):
                    lat.append(stamps[-1] - t0)
            sub.undeclare()
        echo.stdin.close()
        echo.wait(10)
        lat_us = np.array(lat) * 1e6
        results.append(("tcp loopback via router", len(lat), f"{np.percentile(lat_us, 50):.0f}",
                        f"{np.percentile(lat_us, 99):.0f}", f"{lat_us.max():.0f}"))
    finally:
        router.stdin.close()
        router.wait(10)
    table("pose -> command round trip through a Python router (echo client, 100-byte JSON)",
          ["path", "samples", "p50 [us]", "p99 [us]", "max [us]"], results)


def bench_agent():
    from agents.estimator import VisualEstimator
    from agents.policy import decide
    from fleet.wire.messages import agent_config_for

    rows = []
    for law in ({"name": "parallel-vision", "kappa": -1.0}, {"name": "circular-vision", "kappa": 0.05, "omega0": 0.2}):
        for k in (2, 4, 10, 49):
            exp = experiment(k + 1, topology="complete", law=law, avoidance={"enabled": True})
            cfg = agent_config_for(exp, "b", "r1")
            est = VisualEstimator(cfg.neighbours, 0.5, 1.0)
            rng = np.random.default_rng(0)
            ticks = 400
            dt_total = 0.0
            rates = law["name"] == "parallel-vision"  # as agents.node asks
            for i in range(ticks):
                t = i * 0.05
                t0 = time.perf_counter()
                est.add_own(t, 0.01 * i, 0.0, 0.0)
                for j in cfg.neighbours:
                    est.add_neighbour(j, t, *rng.uniform(-3, 3, 2))
                meas, _ = est.measure(t, 0.0, rates)
                decide(cfg, meas, 0.0)
                dt_total += time.perf_counter() - t0
            per = dt_total / ticks
            what = "(18) + (22): bearing, flow, loom" if rates else "(19) + (22): bearing and range only"
            rows.append((what, k, f"{per * 1e6:.0f}", f"{per * 20 * 100:.2f}"))
    table("agent cost per control tick (insert samples, estimate, law)",
          ["law", "neighbours", "us/tick", "CPU % at 20 Hz"], rows)


def bench_recorder():
    import zenoh

    from fleet.wire import transport
    from fleet.run.recorder.writer import Recorder

    rows = []
    for n in (5, 20, 50):
        sock = f"unixsock-stream//tmp/fleet-bench-rec-{time.time_ns()}.sock"
        router = zenoh.open(transport.router_config([sock]))
        try:
            with tempfile.TemporaryDirectory() as d, zenoh.open(transport.client_config([sock])) as rs:
                rec = Recorder(rs, "bench", Path(d) / "r.mcap", {"json": "{}", "version": "bench"})
                pub_proc = subprocess.Popen([sys.executable, "-c", f"""
import json, time, zenoh
from fleet.wire import transport
from fleet.wire.messages import Pose, encode
with zenoh.open(transport.client_config(["{sock}"])) as s:
    pubs = [s.declare_publisher(f"fleet/bench/robot/r{{i}}/{{k}}", congestion_control=zenoh.CongestionControl.BLOCK)
            for i in range({n}) for k in ("pose", "position", "truth")]
    while not all(p.matching_status.matching for p in pubs):
        time.sleep(0.01)
    payload = encode(Pose(seq=1, t=0.0, x=0.1, y=0.2, theta=0.3))
    start = time.monotonic()
    ticks = 200
    for k in range(ticks):  # 20 Hz for 10 s, all robots, 3 channels
        for p in pubs:
            p.put(payload)
        time.sleep(max(0.0, start + (k + 1) / 20 - time.monotonic()))
    print(ticks * len(pubs), flush=True)
"""], stdout=subprocess.PIPE, text=True)
                sent = int(pub_proc.stdout.readline())
                pub_proc.wait()
                rec.wait_received(sent, 10)
                path = rec.close()
                size = path.stat().st_size
                rows.append((n, sent, rec.received, sent - rec.received, rec.max_backlog,
                             f"{sent / 10:.0f}", f"{size / 1e6:.2f}"))
        finally:
            router.close()
    table("recorder at the pose rate (20 Hz, pose+position+truth per robot, 10 s)",
          ["robots", "sent", "recorded", "lost", "max backlog", "msg/s", "file [MB]"], rows)
    bench_recorder_saturation()
    bench_writer()


def _mix(ids, run, ticks):
    """What a run records per tick: pose, position, truth and cmd of every robot, as encoded."""
    from fleet.wire.messages import Cmd, Pose, Position, Truth, encode

    out = []
    for k in range(ticks):
        t = k / 20
        for i, r in enumerate(ids):
            out += [(f"fleet/{run}/robot/{r}/pose", encode(Pose(seq=k, t=t, x=0.1 * i, y=0.2, theta=0.3))),
                    (f"fleet/{run}/robot/{r}/position", encode(Position(seq=k, t=t, x=0.1 * i, y=0.2))),
                    (f"fleet/{run}/robot/{r}/truth", encode(Truth(t=t, x=0.1 * i, y=0.2, theta=0.3, v=0.2, omega=0.1))),
                    (f"fleet/{run}/robot/{r}/cmd", encode(Cmd(seq=k, t=t, v=0.2, omega=0.1)))]
    return out


def bench_recorder_saturation(n=20, ticks=1000):
    """The whole recorder path of a run (Zenoh callback, queue, writer with the viewer channels,
    the progress view) against a publisher process sending as fast as the router lets it."""
    import zenoh

    from fleet.run.progress import Progress
    from fleet.run.recorder.writer import Recorder
    from fleet.view.viewer import spec_for
    from fleet.wire import transport

    exp = experiment(n)
    rows = []
    for rep in range(3):
        sock = f"unixsock-stream//tmp/fleet-bench-rs-{time.time_ns()}.sock"
        router = zenoh.open(transport.router_config([sock]))
        try:
            with tempfile.TemporaryDirectory() as d, zenoh.open(transport.client_config([sock])) as rs:
                prog = Progress(exp, exp.name)
                rec = Recorder(rs, exp.name, Path(d) / "r.mcap", {"json": "{}", "version": "bench"},
                               on_message=prog.on_message, view=spec_for(exp))
                pub = subprocess.Popen([sys.executable, "-c", f"""
import sys, time, zenoh
from bench.run import _mix
from fleet.wire import transport
msgs = _mix({exp.robots.id_list()!r}, {exp.name!r}, {ticks})
with zenoh.open(transport.client_config(["{sock}"])) as s:
    pubs = {{k: s.declare_publisher(k, congestion_control=zenoh.CongestionControl.BLOCK) for k, _ in msgs[:{4 * n}]}}
    while not all(p.matching_status.matching for p in pubs.values()):
        time.sleep(0.01)
    print("ready", flush=True)
    for k, p in msgs:
        pubs[k].put(p)
    print(len(msgs), flush=True)
    sys.stdin.readline()  # the session stays open until everything was received
"""], stdout=subprocess.PIPE, stdin=subprocess.PIPE, text=True, cwd=ROOT)
                assert pub.stdout.readline().strip() == "ready"
                t0 = time.perf_counter()
                sent = int(pub.stdout.readline())
                rec.wait_received(sent, 60)
                dt = time.perf_counter() - t0
                pub.stdin.write("done\n")
                pub.stdin.flush()
                pub.wait()
                rec.close()
                rows.append((rep + 1, sent, rec.received, f"{dt:.2f}", f"{rec.received / dt:.0f}", rec.max_backlog))
        finally:
            router.close()
    table(f"recorder at saturation ({n} robots, pose+position+truth+cmd, publisher as fast as it can, "
          "viewer channels and progress on)", ["rep", "sent", "recorded", "seconds", "msg/s", "max backlog"], rows)


def bench_writer(n=20, ticks=1500):
    """The MCAP writer alone (no network): the recorded channels only, and with the viewer
    channels derived (10 frames per sim second)."""
    from fleet.analysis.recording import RecordingWriter
    from fleet.view.viewer import spec_for

    exp = experiment(n)
    msgs = _mix(exp.robots.id_list(), exp.name, ticks)
    rows = []
    for label, view in (("recorded channels only", None), ("with /tf /scene /log /metrics", spec_for(exp))):
        best = 0.0
        for _rep in range(3):
            with tempfile.TemporaryDirectory() as d:
                w = RecordingWriter(Path(d) / "w.mcap", {"json": "{}", "version": "b"}, view=view)
                t0 = time.perf_counter()
                for topic, payload in msgs:
                    w.write(topic, payload, time.time_ns())
                w.finish()
                best = max(best, len(msgs) / (time.perf_counter() - t0))
        rows.append((label, len(msgs), f"{best:.0f}"))
    table(f"MCAP writer alone ({n} robots, zstd chunks, flush every 0.5 s, best of 3)",
          ["channels", "messages", "msg/s"], rows)


def bench_analyze():
    from fleet.analysis.report import analyze
    from fleet.analysis.recording import write_sim_result
    from fleet.sim import simulate

    rows = []
    with tempfile.TemporaryDirectory() as d:
        for dur in (600.0, 1800.0):
            exp = experiment(5, duration_s=dur, record={"truth_hz": 20.0})
            res = simulate(exp)
            path = write_sim_result(res, Path(d) / f"long{dur:.0f}.mcap")
            t0 = time.perf_counter()
            s = analyze(path)
            dt = time.perf_counter() - t0
            rows.append((f"{dur:.0f}", s["samples"] * 5, f"{path.stat().st_size / 1e6:.1f}", f"{dt:.2f}"))
    table("fleet analyze on long recordings (5 robots, truth at 20 Hz)",
          ["sim seconds", "truth messages", "file [MB]", "analyze [s]"], rows)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("which", nargs="*", default=["all"])
    args = p.parse_args()
    print(f"machine: {platform.processor() or platform.machine()}, {platform.system()} {platform.release()}, "
          f"python {platform.python_version()}, {__import__('os').cpu_count()} cores")
    todo = {"tracker": bench_tracker, "latency": bench_latency, "agent": bench_agent, "recorder": bench_recorder,
            "analyze": bench_analyze}
    for name in (todo if "all" in args.which else args.which):
        todo[name]()


if __name__ == "__main__":
    main()
