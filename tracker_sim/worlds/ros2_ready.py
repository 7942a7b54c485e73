"""What keeps a ROS 2 world's run from starting, and what ends it while it runs, in words.

One line a problem, each naming the robot, the topic and the cause: what of a robot's messages
was refused and why (another frame, a skewed clock, a Y-up mocap), a name the mocap does not
publish (with the nearest it does), no base subscribed to its commands (with the type the topic
carries), a second commander on its cmd_vel, a clock that runs ahead or behind this host's.
``fleet run`` refuses to start on any of them (exit 2) and ``fleet doctor`` prints them under
its table: the same function says both. Each function takes the world
(tracker_sim.worlds.ros2) and says nothing ("" or []) when there is nothing to say.
"""

from __future__ import annotations

import difflib
import statistics

SIM_CLOCK_S = 86400.0  # stamps this far behind the wall clock come from a simulated or replayed clock
UNKNOWN_NODE = "_NODE_NAME_UNKNOWN_"  # an endpoint DDS has found before its node's ROS graph info came


def node_of(info) -> str:
    """A graph endpoint's node as ROS names it: /namespace/name."""
    return f"{info.node_namespace.rstrip('/')}/{info.node_name}"


def complete(w) -> bool:
    """Every robot has a fix, odometry and a base subscribed to its commands, and every node on
    its cmd_vel is known by name (the graph's node info trails DDS's discovery of the endpoint)."""
    return all(delivers(w, k, "mocap") and delivers(w, k, "odom") and not unheard(w, k)
               and not any(UNKNOWN_NODE in name for name in commanders(w, k)) for k in range(len(w.ids)))


def problems(w) -> list[str]:
    """Everything that keeps the run from starting: "r1: <cause naming the topic>", one a line."""
    out = []
    for k, rid in enumerate(w.ids):
        for what, kind in (("no fix", "mocap"), ("no odometry", "odom")):
            if not delivers(w, k, kind):
                why = why_not(w, k, kind)
                out.append(f"{rid}: {what}: {why}" if why else f"{rid}: {what} on {w.topics[rid][kind]}")
            elif clock := clock_problem(w, k, kind):
                out.append(f"{rid}: {clock}")
        if no_base := unheard(w, k):
            out.append(f"{rid}: {no_base}")
        if other := other_commanders(w, k):
            out.append(f"{rid}: {other}")
    return out


def delivers(w, k: int, kind: str) -> bool:
    """Robot k's source of this kind gets its messages through: at least half of what arrived
    passed the checks (a few taken out of many refused, say when a busy host stamped their
    receipt late, are not a working source)."""
    got = w.seen.get((kind, k), {}).get("count", 0)
    refused = sum(c for (what, _), (c, _) in w.refused[k].items() if what == kind)
    return got > 0 and got - refused >= refused


def offset_s(w, k: int, kind: str) -> float | None:
    """The median of a source's stamp minus its receipt [s]: its clock's offset from this host's,
    less the transport's delay (positive: ahead). None before any message."""
    got = w.offset_ns[(kind, k)]
    return statistics.median(got) / 1e9 if got else None


def clock_problem(w, k: int, kind: str) -> str:
    """"" unless robot k's source of this kind runs further ahead or behind this host's clock
    than the config allows; then by how much, and the field."""
    off = offset_s(w, k, kind)
    if off is None:
        return ""
    topic = w.topics[w.ids[k]][kind]
    n = len(w.offset_ns[(kind, k)])
    if off > w.cfg.max_clock_ahead_s:
        return (f"the stamps on {topic} run {off * 1e3:.1f} ms ahead of this host's clock (median of {n}, stamp "
                f"against receipt; world.ros2.max_clock_ahead_s {w.cfg.max_clock_ahead_s * 1e3:g} ms): synchronise "
                f"the two hosts' clocks (chrony or PTP)")
    if -off > w.cfg.max_clock_behind_s:
        return (f"the stamps on {topic} run {-off * 1e3:.1f} ms behind this host's clock (median of {n}; "
                f"world.ros2.max_clock_behind_s {w.cfg.max_clock_behind_s * 1e3:g} ms): "
                + (sim_clock(w) if -off > SIM_CLOCK_S else "a clock behind this host's, or a slow link"))
    return ""


def sim_clock(w) -> str:
    """Why stamps days behind the wall clock are refused, naming /clock's publishers if any."""
    try:
        pubs = sorted({node_of(i) for i in w.node.get_publishers_info_by_topic("/clock")})
    except Exception:  # noqa: BLE001 - the graph is going
        pubs = []
    by = f" ({', '.join(pubs)} publishes /clock)" if pubs else ""
    return (f"a simulated or replayed clock{by}: fleet stamps and judges on this host's wall clock, so "
            f"use_sim_time is not supported; run the lab's drivers on the wall clock")


def why_not(w, k: int, kind: str) -> str:
    """Why robot k has no message of this kind yet, in words: what was refused, and the field
    to look at; for the mocap also a topic with nothing on it, and the nearest one the mocap
    publishes that no robot maps to; "" for odometry of which nothing arrived at all."""
    topic = w.topics[w.ids[k]]["odom" if kind == "odom" else "mocap"]
    cfg = w.cfg
    parts = []
    for (what, reason), (count, example) in sorted(w.refused[k].items()):
        if what != kind:
            continue
        if reason == "frame":
            parts.append(f"{count} in frame {example!r} refused on {topic} (world.ros2.frame_id is {cfg.frame_id!r})")
        elif reason == "future":
            parts.append(f"{count} stamped {example:.3f} s in the future on {topic}: the publisher's clock "
                         f"is ahead of this host's (world.ros2.future_s {cfg.future_s:g} s)")
        elif reason == "old" and -example > SIM_CLOCK_S:
            parts.append(f"{count} stamped {-example:.0f} s in the past on {topic}: {sim_clock(w)}")
        elif reason == "old":
            parts.append(f"{count} stamped {-example:.3f} s in the past on {topic}: the publisher's clock is "
                         f"behind this host's, or a replayed or simulated clock (world.ros2.max_fix_age_s "
                         f"{cfg.max_fix_age_s:g} s)")
        elif reason == "tilted":
            parts.append(f"{count} tilted {example or 0:.0f} deg from the floor on {topic}: the mocap's up axis is "
                         f"not z (Motive streams Y-up by default: set its up axis to Z; world.ros2.max_tilt_deg "
                         f"{cfg.max_tilt_deg:g})")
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


def commanders(w, k: int) -> list[str]:
    """The nodes other than fleet's that publish on robot k's command topic."""
    try:
        return sorted({node_of(i) for i in w.node.get_publishers_info_by_topic(w.topics[w.ids[k]]["cmd"])
                       if i.node_name != w.node.get_name()})
    except Exception:  # noqa: BLE001 - the graph is going: nothing to say
        return []


def other_commanders(w, k: int) -> str:
    """"" unless another node publishes on robot k's command topic (a teleop left running, a
    second controller, a fleet run in progress): then which, in words."""
    others = commanders(w, k)
    return (f"{', '.join(others)} also publishes to {w.topics[w.ids[k]]['cmd']}: the robot would have two "
            f"commanders (a teleop left running?)") if others else ""


def readers(w, k: int) -> list:
    """The graph's subscriptions on robot k's command topic (TopicEndpointInfo: node, type, QoS)."""
    try:
        return list(w.node.get_subscriptions_info_by_topic(w.topics[w.ids[k]]["cmd"]))
    except Exception:  # noqa: BLE001 - the graph is going
        return []


def matched(w, k: int) -> bool:
    """A base receives robot k's commands: a reader matched to fleet's publisher (the run), or
    one on the graph of the right type that fleet's publisher (reliable, volatile) would match
    (the doctor, which publishes nothing): a reader of either reliability, not transient local."""
    if w.cmd_pubs:
        return w.cmd_pubs[k].get_subscription_count() > 0
    from rclpy.qos import DurabilityPolicy

    return any(r.topic_type == w.cmd_type_name and r.qos_profile.durability != DurabilityPolicy.TRANSIENT_LOCAL
               for r in readers(w, k))


def unheard(w, k: int) -> str:
    """"" when a base subscribes to robot k's command topic; else why not, in words (another
    message type on that topic is a cmd_type that does not match the base's)."""
    if matched(w, k):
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


def scan_bodies(w) -> None:
    """Rigid bodies the mocap publishes that no robot maps to (a mocap_name typo, a stray
    marker set): their topics, matched on the mocap template, from the ROS graph. fleet never
    subscribes to them, so they cannot reach the EKF; each is counted (ros_unmapped) and told once."""
    mapped = {w.topics[rid]["mocap"] for rid in w.ids}
    try:
        names = w.node.get_topic_names_and_types()
    except Exception:  # noqa: BLE001 - the graph is not there yet (or going): next scan
        return
    for name, _types in names:
        if name not in mapped and name not in w.unmapped and w.mocap_pattern.match(name):
            w.unmapped.add(name)
            w.counts["ros_unmapped"] += 1
            w.warnings.append(f"world: the mocap publishes {name}, which no robot maps to "
                              f"(world.ros2.robots.<id>.mocap_name)")


def watch_commands(w) -> None:
    """While the run commands: a base whose cmd_vel loses its last reader (its driver restarted
    or died) or gains another publisher (a teleop started) is a world fault, like a lost sensor."""
    for k, rid in enumerate(w.ids):
        if w.lost[k] or w.ended:
            continue
        topic = w.topics[rid]["cmd"]
        if w.heard_once[k] and w.cmd_pubs[k].get_subscription_count() == 0:
            w.counts["ros_base_left"] += 1
            w.lose(k, f"robot {rid}: no base subscribes to {topic} any more at t = {w.now_t:.2f} s (its driver "
                      f"restarted or died?)")
        elif others := commanders(w, k):
            w.counts["ros_other_commander"] += 1
            w.lose(k, f"robot {rid}: {', '.join(others)} publishes to {topic} too at t = {w.now_t:.2f} s: the robot "
                      f"has two commanders (a teleop started?)")
