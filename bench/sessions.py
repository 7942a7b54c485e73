"""How many client sessions a zenoh router takes here: python -m bench.sessions [N[xK] ...].

No fleet code on the path: K plain routers (fleet's router config, open mode; routers 2..K dial
the first, as fleet run's relays do) and N processes, each opening one client session to
router k % K (forked from this process before it opens any) and holding it. Prints how many
failed to connect within the client's connect timeout. One router's ceiling (~350 here) is
why fleet run spreads hundreds of agents over relay routers (docs/benchmarks.md).
"""

from __future__ import annotations

import os
import subprocess
import sys
import time

import zenoh

from fleet.wire import transport

PORT = 7990


def start_router(endpoint: str, upstream: list[str]) -> subprocess.Popen:
    router = subprocess.Popen([sys.executable, "-c", f"""
import json, sys, zenoh
from fleet.wire import transport
cfg = transport.router_config([{endpoint!r}])
cfg.insert_json5("connect/endpoints", json.dumps({upstream!r}))
with zenoh.open(cfg):
    print("up", flush=True)
    sys.stdin.read()
"""], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    router.stdout.readline()
    return router


def probe(n: int, routers: int = 1) -> tuple[int, float]:
    endpoints = [f"tcp/127.0.0.1:{PORT + k}" for k in range(routers)]
    procs = [start_router(ep, endpoints[:1] if k else []) for k, ep in enumerate(endpoints)]
    t0 = time.monotonic()
    kids = []
    for k in range(n):
        pid = os.fork()  # no session is open in this process: forking is safe (ZENOH.md)
        if pid == 0:
            try:
                with zenoh.open(transport.client_config([endpoints[k % routers]], None)):
                    time.sleep(max(1.0, 60.0 - (time.monotonic() - t0)))  # hold it while the rest connect
                os._exit(0)
            except zenoh.ZError:
                os._exit(3)
        kids.append(pid)
    failed = 0
    for pid in kids:
        _, status = os.waitpid(pid, 0)
        failed += os.waitstatus_to_exitcode(status) != 0
    for router in procs:
        router.stdin.close()
        router.wait(10)
    return failed, time.monotonic() - t0


def main() -> None:
    cases = [tuple(int(x) for x in (a.split("x") + ["1"])[:2]) for a in sys.argv[1:]] or [
        (300, 1), (400, 1), (500, 1), (500, 2)]
    print("| client sessions | routers | failed to connect | wall [s] |\n|---|---|---|---|")
    for n, routers in cases:
        failed, wall = probe(n, routers)
        print(f"| {n} | {routers} | {failed} | {wall:.0f} |", flush=True)


if __name__ == "__main__":
    main()
