"""The bare lockstep loop on zenoh-python, the ceiling fleet's hot path sits under: real
programs, each ``python -m bench.loop.<name> ARGS`` with a ``main()``, started by bench.perf
and bench.roles.

- ``router``: a zenoh router on loopback (prints its TCP locator, runs until stdin closes);
- ``tracker``: publishes 3 messages a robot a tick and waits for one answer from each of n agents;
- ``agent``: answers each pose, from the callback, a queue-fed thread or the FIFO channel;
- ``throughput``: one publisher to one subscriber through the router;
- ``tracker_work``, ``agent_work``, ``observer_work``: the same loop whose roles do fleet's work
  (its core, views, estimator, law (19), progress and viewer) with none of fleet's nodes around;
- ``floor``: a bare subscriber taking every sample into Python as the recorder does.
"""

from __future__ import annotations

import zenoh


def client(ep: str) -> zenoh.Config:
    """A plain client session's config on one endpoint (none of fleet's settings)."""
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", f'["{ep}"]')
    conf.insert_json5("scouting/multicast/enabled", "false")
    return conf
