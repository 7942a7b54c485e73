"""Why a robot of a ROS 2 world is not ready at the start, in words: what of its messages was
refused and why (another frame, a skewed clock), a name the mocap does not publish (with the
nearest it does), no base subscribed to its commands (with the type the topic carries), or a
second commander on its cmd_vel. Each function takes the world (tracker_sim.worlds.ros2) and a
robot's index, and says nothing ("") when there is nothing to say."""

from __future__ import annotations

import difflib


def not_ready(w) -> list[str]:
    """Each robot that lacks a fix, odometry, a base subscribed to its commands, or has a
    second commander: "r1 (what it lacks; ...)", one entry a robot."""
    out = []
    for k, rid in enumerate(w.ids):
        lack = []
        for what, has, kind in (("no fix", w.has_fix[k], "mocap"), ("no odometry", w.has_odom[k], "odom")):
            if not has:
                why = why_not(w, k, kind)
                lack.append(f"{what}: {why}" if why else what)
        if no_base := unheard(w, k):
            lack.append(no_base)
        if other := other_commanders(w, k):
            lack.append(other)
        if lack:
            out.append(f"{rid} ({'; '.join(lack)})")
    return out


def why_not(w, k: int, kind: str) -> str:
    """Why robot k has no message of this kind yet, in words: what was refused, and the field
    to look at; for the mocap also a topic with nothing on it, and the nearest one the mocap
    publishes that no robot maps to; "" for odometry of which nothing arrived at all."""
    topic = w.topics[w.ids[k]]["odom" if kind == "odom" else "mocap"]
    parts = []
    for (what, reason), (count, example) in sorted(w.refused[k].items()):
        if what != kind:
            continue
        if reason == "frame":
            parts.append(f"{count} in frame {example!r} refused on {topic} (world.ros2.frame_id is "
                         f"{w.cfg.frame_id!r})")
        elif reason == "future":
            parts.append(f"{count} stamped {example:.3f} s in the future on {topic}: the publisher's clock "
                         f"is ahead of this host's (world.ros2.future_s {w.cfg.future_s:g} s)")
        elif reason == "old":
            parts.append(f"{count} stamped {-example:.3f} s in the past on {topic}: the publisher's clock is "
                         f"behind this host's, or a replayed or simulated clock (world.ros2.max_fix_age_s "
                         f"{w.cfg.max_fix_age_s:g} s)")
        else:
            parts.append(f"{count} refused on {topic} ({reason})")
    if not parts and kind == "mocap":  # nothing at all on its topic: a name that is not the mocap's?
        near = difflib.get_close_matches(topic, sorted(w.unmapped), n=1, cutoff=0.6)
        if near:
            parts.append(f"nothing on {topic}; the mocap publishes {near[0]}, which no robot maps to "
                         f"(world.ros2.robots.{w.ids[k]}.mocap_name: did you mean {body_of(w, near[0])!r}?)")
        else:
            parts.append(f"nothing on {topic}")
    return "; ".join(parts)

def body_of(w, topic: str) -> str:
    """The rigid body's name in a mocap topic (the template's {id})."""
    head, _, tail = w.cfg.topics.mocap.partition("{id}")
    return topic[len(head):len(topic) - len(tail)] if tail else topic[len(head):]

def other_commanders(w, k: int) -> str:
    """"" unless another node publishes on robot k's command topic (a teleop left running, a
    second controller): then which, in words."""
    topic = w.topics[w.ids[k]]["cmd"]
    try:
        others = sorted({f"{i.node_namespace.rstrip('/')}/{i.node_name}"
                         for i in w.node.get_publishers_info_by_topic(topic)
                         if i.node_name != w.node.get_name()})
    except Exception:  # noqa: BLE001 - the graph is going: nothing to say
        return ""
    return (f"{', '.join(others)} also publishes to {topic}: the robot would have two commanders (a teleop "
            f"left running?)") if others else ""

def unheard(w, k: int) -> str:
    """"" when a base subscribes to robot k's command topic; else why not, in words (another
    message type on that topic is a cmd_type that does not match the base's)."""
    if w.cmd_pubs[k].get_subscription_count() > 0:
        return ""
    topic = w.topics[w.ids[k]]["cmd"]
    try:
        types = sorted({t for name, ts in w.node.get_topic_names_and_types() if name == topic for t in ts}
                       - {w.cmd_type_name})
    except Exception:  # noqa: BLE001 - the graph is going: say only what is known
        types = []
    other = (f": the topic carries {', '.join(types)} (world.ros2.cmd_type is {w.cfg.cmd_type})"
             if types else " (is the base's driver running, on this ROS domain?)")
    return f"no base subscribes to {topic} as {w.cmd_type_name}{other}"
