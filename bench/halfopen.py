"""What zenoh does with half-open links at the router's cap: python -m bench.halfopen [N ...].

A router with fleet's config (accept_pending, accept_timeout from fleet.wire.transport) on a
loopback port; N idle TCP sockets that never say a word; then, for each N: how long the
router holds one idle socket before it drops it (the socket's EOF), and how long a legitimate
client's session takes to open beside them (with fleet's connect timeout). Bounded: at
most a few thousand sockets to 127.0.0.1, each closed at the end.
"""

from __future__ import annotations

import socket
import subprocess
import sys
import threading
import time

import zenoh

from fleet.wire import transport

PORT = 7980


def start_router(endpoint: str, extra: dict) -> subprocess.Popen:
    router = subprocess.Popen([sys.executable, "-c", f"""
import json, sys, zenoh
from fleet.wire import transport
cfg = transport.router_config([{endpoint!r}])
for k, v in {extra!r}.items():  # an experiment's override of fleet's settings
    cfg.insert_json5(k, json.dumps(v))
with zenoh.open(cfg):
    print("up", flush=True)
    sys.stdin.read()
"""], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    router.stdout.readline()
    return router


def held_s(sock: socket.socket, limit_s: float = 30.0) -> float | None:
    """Seconds until the router closes an idle socket (None: still open after limit_s)."""
    t0 = time.monotonic()
    sock.settimeout(limit_s)
    try:
        data = sock.recv(1)
    except (socket.timeout, TimeoutError):
        return None
    except OSError:
        pass
    else:
        if data:
            return None
    return time.monotonic() - t0


def probe(n: int, extra: dict | None = None) -> dict:
    endpoint = f"tcp/127.0.0.1:{PORT}"
    router = start_router(endpoint, extra or {})
    idle: list[socket.socket] = []
    try:
        for _ in range(n):
            idle.append(socket.create_connection(("127.0.0.1", PORT)))
        first = threading.Thread(target=lambda: out.__setitem__("held_s", held_s(idle[0])))
        out: dict = {"idle": n}
        first.start()
        t0 = time.monotonic()
        try:
            with zenoh.open(transport.client_config([endpoint], None)):
                out["connect_s"] = time.monotonic() - t0
        except zenoh.ZError:
            out["connect_s"] = None
        first.join()
        return out
    finally:
        for s in idle:
            s.close()
        router.stdin.close()
        router.wait(10)


def main(argv: list[str]) -> None:
    extra = {}
    for a in [a for a in argv if "=" in a]:  # e.g. transport/unicast/accept_timeout=1500
        k, v = a.split("=", 1)
        extra[k] = int(v)
    argv = [a for a in argv if "=" not in a]
    counts = [int(a) for a in argv] or [10, transport.ACCEPT_PENDING - 1, transport.ACCEPT_PENDING,
                                        2 * transport.ACCEPT_PENDING]
    print(f"router: accept_pending {transport.ACCEPT_PENDING}, accept_timeout {transport.ACCEPT_TIMEOUT_MS} ms"
          + (f", overridden: {extra}" if extra else ""))
    print(f"{'idle sockets':>12} | {'one held for [s]':>16} | {'a client connects in [s]':>24}")
    for n in counts:
        r = probe(n, extra)
        held = "open > 30" if r["held_s"] is None else f"{r['held_s']:.2f}"
        conn = "refused" if r["connect_s"] is None else f"{r['connect_s']:.2f}"
        print(f"{n:>12} | {held:>16} | {conn:>24}", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
