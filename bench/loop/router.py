"""A zenoh router for the bare loop: python -m bench.loop.router SOCKET; prints its TCP locator."""

from __future__ import annotations

import json
import sys

import zenoh

from fleet.run.router import locators
from fleet.wire import transport


def main(argv=None) -> None:
    sock = (argv or sys.argv[1:])[0]
    cfg = transport.router_config(["tcp/127.0.0.1:0", sock])
    cfg.insert_json5("adminspace", json.dumps({"enabled": True, "permissions": {"read": True, "write": False}}))
    with zenoh.open(cfg) as s:
        print([loc for loc in locators(s) if loc.startswith("tcp/")][0], flush=True)
        sys.stdin.read()


if __name__ == "__main__":
    main()
