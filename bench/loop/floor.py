"""A bare subscriber: python -m bench.loop.floor EP KEYEXPR [CREDENTIALS].

Every sample under KEYEXPR taken into Python as the recorder takes it (key, bytes, source
stamp) and dropped. bench.roles --floor runs it beside the recorder in a fleet run, with the
supervisor's identity (its CPU a message is the floor under any Python recorder there); bare +
work runs it as the loop's recorder. "ready" once subscribed, then each stdin line asks for the
count so far.
"""

from __future__ import annotations

import sys
import threading

import zenoh

from fleet.wire import transport
from fleet.wire.acl import read_credentials


def take_all(sub, got: list) -> None:
    """Take each sample of sub into Python as the recorder does (key, bytes, source stamp), drop
    it and count it in got[0], until the subscriber goes (bench.recorder's bare subscriber too)."""
    while True:
        try:
            smp = sub.recv()
        except zenoh.ZError:
            return
        ts = smp.timestamp
        str(smp.key_expr), smp.payload.to_bytes(), ts.get_time_as_ntp64().as_nanos() if ts else None
        got[0] += 1


def main(argv=None) -> None:
    ep, key, *cred = argv or sys.argv[1:]
    with zenoh.open(transport.client_config([ep], read_credentials(cred[0]) if cred else None)) as s:
        sub = s.declare_subscriber(key, zenoh.handlers.FifoChannel(1 << 16))
        got = [0]
        threading.Thread(target=take_all, args=(sub, got), daemon=True).start()
        print("ready", flush=True)
        for _line in sys.stdin:
            print(got[0], flush=True)


if __name__ == "__main__":
    main()
