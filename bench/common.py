"""What the benchmarks share: bench.perf's run shape (``config``) and the bare lockstep loop
on zenoh-python (its tracker, agent and throughput programs, and a router to run them on)."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
TICKS = 401


def config(n: int, graph: str, mode: str, hz: float, noise: bool, ticks: int = TICKS, transport: str = "keys") -> dict:
    side = float(max(1.5, 0.45 * np.sqrt(n)))
    return {"name": f"perf-{mode}-{n}", "seed": 1, "duration_s": (ticks - 1) / hz,
            "robots": {"count": n, "random": {"area": [-side, side, -side, side], "min_separation": 0.4},
                       "on_contact": "pass"},  # the cost of the hot path, not whether bodies touch
            "topology": graph, "law": {"name": "circular-vision", "kappa": 0.05, "omega0": 0.2},
            "criterion": {"kind": "none", "allow_contact": True}, "noise": {"enabled": noise},
            "clock": {"mode": mode}, "tracker": {"pose_hz": hz, "transport": transport}}


# the bare loop's tracker up to its first tick (bench.roles times its own loop after this head):
# 3 publishers a robot, one subscriber to every answer, the pose payload given as {payload}
LOOP_TRACKER_HEAD = """
import sys, threading, time, zenoh
n, ticks = {n}, {ticks}
conf = zenoh.Config(); conf.insert_json5("mode", '"client"'); conf.insert_json5("connect/endpoints", '["{ep}"]')
conf.insert_json5("scouting/multicast/enabled", "false")
with zenoh.open(conf) as s:
    pubs = [s.declare_publisher(f"loop/r{{i}}/{{k}}") for i in range(n) for k in ("pose", "position", "truth")]
    got = [0]
    cv = threading.Condition()
    def reply(_smp):
        with cv:
            got[0] += 1
            cv.notify()
    sub = s.declare_subscriber("loop/*/cmd", reply)
    while not all(p.matching_status.matching for p in pubs[::3]):
        time.sleep(0.01)
    payload = {payload}
    def tick():  # one tick: every robot's messages out, then every answer in
        with cv:
            got[0] = 0
        for p in pubs:
            p.put(payload)
        with cv:
            cv.wait_for(lambda: got[0] >= n, 5)
"""
LOOP_POSE = b'{"ver":1,"seq":1,"t":0.05,"x":0.1,"y":0.2,"theta":0.3,"cov":[0,0,0,0,0,0,0,0,0]}'

LOOP_TRACKER = LOOP_TRACKER_HEAD + """    per = []
    for k in range(ticks):
        t0 = time.perf_counter()
        tick()
        per.append(time.perf_counter() - t0)
    per.sort()
    print(ticks / sum(per), per[len(per) // 2], flush=True)
"""

LOOP_AGENT = """
import queue, sys, threading, zenoh
conf = zenoh.Config(); conf.insert_json5("mode", '"client"'); conf.insert_json5("connect/endpoints", '["{ep}"]')
conf.insert_json5("scouting/multicast/enabled", "false")
answer = b'{{"ver":1,"seq":1,"t":0.05,"v":0.2,"omega":0.1}}'
with zenoh.open(conf) as s:
    pub = s.declare_publisher("loop/r{i}/cmd")
    if "{how}" == "callback":  # answer inside the zenoh callback
        sub = s.declare_subscriber("loop/r{i}/pose", lambda smp: pub.put(answer))
    elif "{how}" == "queue":  # hand the sample to the main thread, answer from there
        q = queue.SimpleQueue()
        sub = s.declare_subscriber("loop/r{i}/pose", lambda smp: q.put(smp.payload.to_bytes()))
        threading.Thread(target=lambda: [pub.put(answer) for _ in iter(q.get, None)], daemon=True).start()
    else:  # block on the subscriber's own FIFO channel in a thread of ours
        sub = s.declare_subscriber("loop/r{i}/pose")
        threading.Thread(target=lambda: [pub.put(answer) for _ in sub], daemon=True).start()
    print("ready", flush=True)
    sys.stdin.read()
"""

THROUGHPUT = """
import sys, threading, time, zenoh
conf = zenoh.Config(); conf.insert_json5("mode", '"client"'); conf.insert_json5("connect/endpoints", '["{ep}"]')
conf.insert_json5("scouting/multicast/enabled", "false")
with zenoh.open(conf) as s:
    if sys.argv[1] == "sub":
        n = [0]
        done = threading.Event()
        def cb(_smp):
            n[0] += 1
            if n[0] == {count}:
                done.set()
        sub = s.declare_subscriber("tp/x", cb)
        print("ready", flush=True)
        t0 = None
        sys.stdin.readline()
        t0 = time.perf_counter()
        done.wait(60)
        print({count} / (time.perf_counter() - t0), flush=True)
    else:
        pub = s.declare_publisher("tp/x", congestion_control=zenoh.CongestionControl.BLOCK)
        while not pub.matching_status.matching:
            time.sleep(0.01)
        for _ in range({count}):
            pub.put(b'{{"ver":1,"seq":1,"t":0.05,"x":0.1,"y":0.2}}')
        sys.stdin.readline()
"""


def _router():
    sock = f"unixsock-stream//tmp/fleet-perf-{time.time_ns()}.sock"
    proc = subprocess.Popen([sys.executable, "-c", f"""
import json, sys, zenoh
from fleet.wire import transport
cfg = transport.router_config(["tcp/127.0.0.1:0", "{sock}"])
cfg.insert_json5("adminspace", json.dumps({{"enabled": True, "permissions": {{"read": True, "write": False}}}}))
with zenoh.open(cfg) as s:
    from fleet.run.router import locators
    print([l for l in locators(s) if l.startswith("tcp/")][0], flush=True)
    sys.stdin.read()
"""], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, cwd=ROOT)
    return proc, proc.stdout.readline().strip()
