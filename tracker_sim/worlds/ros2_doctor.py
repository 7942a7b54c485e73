"""``fleet doctor``'s look at a lab's ROS 2 graph: the world's own subscriptions and checks,
with no publisher at all (nothing on the lab's graph changes, no wheel can move), for a few
seconds; then a table per robot and the problems, which are the very lines with which
``fleet run`` would refuse to start (tracker_sim.worlds.ros2_ready.problems).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

from tracker_sim.worlds import ros2_ready as ready
from tracker_sim.worlds.ros2 import Ros2World


@dataclass
class Checkup:
    """What the doctor saw: a table's lines per robot, unmapped rigid bodies, the problems."""

    robots: dict[str, list[str]] = field(default_factory=dict)
    unmapped: list[str] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)
    waited_s: float = 0.0

    def lines(self) -> list[str]:
        out = []
        for rid, rows in self.robots.items():
            mine = [p for p in self.problems if p.startswith(f"{rid}: ")]
            out.append(f"{rid}  {'ready' if not mine else f'{len(mine)} problem' + ('s' if len(mine) > 1 else '')}")
            out += ["  " + r for r in rows]
        if self.unmapped:
            out.append("unmapped rigid bodies (no robot maps to them): " + ", ".join(self.unmapped))
        return out


def _endpoints(infos) -> str:
    """Nodes on a topic with their type and QoS, or 'none'."""
    got = [f"{ready.node_of(i)} ({i.topic_type}, "
           f"{i.qos_profile.reliability.name.lower().replace('_', ' ')}, "
           f"{i.qos_profile.durability.name.lower().replace('_', ' ')})" for i in infos]
    return ", ".join(sorted(got)) if got else "none"


def _source(w: Ros2World, k: int, kind: str) -> str:
    """One sensor row: topic, rate, frame, clock offset, (mocap) height and tilt, publishers."""
    topic = w.topics[w.ids[k]][kind]
    s = w.seen.get((kind, k))
    parts = [f"{kind:<6} {topic}"]
    if s is None or s["count"] < 2:
        parts.append("nothing received" if s is None else "1 message")
    else:
        parts.append(f"{(s['count'] - 1) / max(s['last'] - s['first'], 1e-9):.1f} Hz")
        parts.append(f"frame {s['frame']!r}")
        off = ready.offset_s(w, k, kind)
        if off is not None:
            parts.append(f"stamp-receipt {off * 1e3:+.1f} ms")
        if kind == "mocap" and "z" in s:
            parts.append(f"z {s['z']:.2f} m, tilt {s['tilt']:.0f} deg")
    try:
        pubs = w.node.get_publishers_info_by_topic(topic)
    except Exception:  # noqa: BLE001 - the graph is going
        pubs = []
    parts.append(f"publishers: {_endpoints(pubs)}")
    return "  ".join(parts)


def _commands(w: Ros2World, k: int) -> str:
    topic = w.topics[w.ids[k]]["cmd"]
    others = ready.commanders(w, k)
    return (f"cmd    {topic}  readers: {_endpoints(ready.readers(w, k))}  other publishers: "
            f"{', '.join(others) if others else 'none'}")


def examine(exp, window_s: float, stop=None) -> Checkup:
    """Join the lab's graph for window_s (at least; longer until every robot is complete or the
    world's start_timeout_s), then say what is there."""
    import threading

    stop = stop or threading.Event()
    counts: dict[str, int] = {}
    w = Ros2World(exp, counts, log=lambda _msg: None, commanding=False, node_name="fleet_doctor")
    began = time.monotonic()
    try:
        cfg = exp.world.ros2
        w.settle(max(window_s, cfg.start_timeout_s), stop, max(window_s, cfg.discovery_s))
        up = Checkup(problems=ready.problems(w), waited_s=time.monotonic() - began,
                     unmapped=[f"{t} (rigid body {ready.body_of(w, t)!r})" for t in sorted(w.unmapped)])
        for k, rid in enumerate(w.ids):
            up.robots[rid] = [_commands(w, k), _source(w, k, "odom"), _source(w, k, "mocap")]
        return up
    finally:
        w.close()
