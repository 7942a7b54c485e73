"""How many client sessions one zenoh router takes here: python -m bench.sessions [N ...].

No fleet code on the path: a plain router (fleet's router config, open mode) and N processes,
each opening one client session (forked from this process before it opens any) and holding it.
Prints how many failed to connect within the client's connect timeout. This is the ceiling
behind n = 500 not starting (docs/benchmarks.md).
"""

from __future__ import annotations

import os
import subprocess
import sys
import time

import zenoh

from fleet.wire import transport

ENDPOINT = "tcp/127.0.0.1:7999"


def probe(n: int) -> tuple[int, float]:
    router = subprocess.Popen([sys.executable, "-c", f"""
import sys, zenoh
from fleet.wire import transport
with zenoh.open(transport.router_config([{ENDPOINT!r}])):
    print("up", flush=True)
    sys.stdin.read()
"""], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    router.stdout.readline()
    t0 = time.monotonic()
    kids = []
    for k in range(n):
        pid = os.fork()  # no session is open in this process: forking is safe (ZENOH.md)
        if pid == 0:
            try:
                with zenoh.open(transport.client_config([ENDPOINT], None)):
                    time.sleep(max(1.0, 60.0 - (time.monotonic() - t0)))  # hold it while the rest connect
                os._exit(0)
            except zenoh.ZError:
                os._exit(3)
        kids.append(pid)
    failed = 0
    for pid in kids:
        _, status = os.waitpid(pid, 0)
        failed += os.waitstatus_to_exitcode(status) != 0
    router.stdin.close()
    router.wait(10)
    return failed, time.monotonic() - t0


def main() -> None:
    sizes = [int(a) for a in sys.argv[1:]] or [200, 300, 400]
    print("| client sessions | failed to connect | wall [s] |\n|---|---|---|")
    for n in sizes:
        failed, wall = probe(n)
        print(f"| {n} | {failed} | {wall:.0f} |", flush=True)


if __name__ == "__main__":
    main()
