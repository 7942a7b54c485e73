"""Every Zenoh key expression of a run, spelled in one place (docs/design.md, "Keys").

    fleet/<run>/robot/<id>/{pose,position,truth,cmd,alive,events}
    fleet/<run>/config/robot/<id>, fleet/<run>/config/tracker
    fleet/<run>/tracker/{alive,events}
    fleet/<run>/supervisor/events
    fleet/<run>/clock

Events have one key per source (docs/design.md, Trust): provenance is the key, never the payload.
"""

from __future__ import annotations

import re
from typing import NamedTuple

from fleet.errors import BadKeyError

# An id is one key chunk: no wildcard, no separator, no trailing newline (fullmatch, not "$"),
# and no leading "-" (it would read as an option on a child's command line).
ID_PATTERN = "[A-Za-z0-9_][A-Za-z0-9_-]*"
ID_RE = re.compile(ID_PATTERN)
ROBOT_TOPICS = ("pose", "position", "view", "truth", "cmd", "alive", "events")


def is_id(value) -> bool:
    return isinstance(value, str) and ID_RE.fullmatch(value) is not None


def check_id(value: str, what: str = "robot id") -> str:
    """Return value if it is a valid id chunk (ID_PATTERN), else raise BadKeyError."""
    if not is_id(value):
        raise BadKeyError(f"invalid {what} {value!r}: must match {ID_PATTERN}")
    return value


def root(run: str) -> str:
    return f"fleet/{check_id(run, 'run id')}"


def everything(run: str) -> str:
    """All keys of a run (what the recorder subscribes to)."""
    return f"{root(run)}/**"


def robot(run: str, rid: str, topic: str) -> str:
    if topic not in ROBOT_TOPICS:
        raise BadKeyError(f"unknown robot topic {topic!r}")
    return f"{root(run)}/robot/{check_id(rid)}/{topic}"


def pose(run: str, rid: str) -> str:
    return robot(run, rid, "pose")


def position(run: str, rid: str) -> str:
    return robot(run, rid, "position")


def view(run: str, rid: str) -> str:
    """Transport 'view': all robot <id> may see of a tick in one message, for it alone."""
    return robot(run, rid, "view")


def truth(run: str, rid: str) -> str:
    return robot(run, rid, "truth")


def cmd(run: str, rid: str) -> str:
    return robot(run, rid, "cmd")


def alive(run: str, rid: str) -> str:
    return robot(run, rid, "alive")


def all_robots(run: str, topic: str) -> str:
    """Wildcard over robots for one topic, e.g. every cmd (the tracker's subscription)."""
    if topic not in ROBOT_TOPICS:
        raise BadKeyError(f"unknown robot topic {topic!r}")
    return f"{root(run)}/robot/*/{topic}"


def agent_config(run: str, rid: str) -> str:
    return f"{root(run)}/config/robot/{check_id(rid)}"


def all_configs(run: str) -> str:
    """Every config key of a run (the supervisor's queryable)."""
    return f"{root(run)}/config/**"


def tracker_config(run: str) -> str:
    return f"{root(run)}/config/tracker"


def clock(run: str) -> str:
    return f"{root(run)}/clock"


def robot_events(run: str, rid: str) -> str:
    """Agent <rid>'s lifecycle, warnings and counts (only robot-<rid> may put here)."""
    return robot(run, rid, "events")


def tracker_events(run: str) -> str:
    """The run's lifecycle (started, finished), faults and counts: the tracker's only."""
    return f"{root(run)}/tracker/events"


def supervisor_events(run: str) -> str:
    return f"{root(run)}/supervisor/events"


def per_tick(run: str, ids, views: bool) -> list[str]:
    """The exact keys a run's frequent messages come on: per robot its view (transport view) or
    pose and position, its truth, command and events; the clock and the tracker's and the
    supervisor's events. A wildcard subscriber declares those it takes to zenoh
    (fleet.wire.transport.declare_keys)."""
    out = []
    for rid in ids:
        out += [view(run, rid)] if views else [pose(run, rid), position(run, rid)]
        out += [truth(run, rid), cmd(run, rid), robot_events(run, rid)]
    return out + [clock(run), tracker_events(run), supervisor_events(run)]


def recorder_alive(run: str) -> str:
    """The recorder process's liveliness token (declared after its subscriber)."""
    return f"{root(run)}/supervisor/recorder"


def recorder_stop(run: str) -> str:
    """The recorder's put to itself that ends its writer's wait (only the supervisor's
    identity may put under supervisor/**); never recorded."""
    return f"{root(run)}/supervisor/recorder/stop"


def tracker_alive(run: str) -> str:
    return f"{root(run)}/tracker/alive"


ROS2 = "ros2"  # fleet/<run>/ros2/<pkg>/msg/<Type>/<topic>: a ROS 2 world's traffic, CDR bytes, for the recording


def ros2(run: str, type_name: str, topic: str) -> str:
    """The key a ROS 2 message of type pkg/msg/Type on topic travels to the recorder on."""
    return f"{root(run)}/{ROS2}/{type_name}/{topic.strip('/')}"


def all_ros2(run: str) -> str:
    return f"{root(run)}/{ROS2}/**"


def ros2_topic(key: str) -> tuple[str, str] | None:
    """(type name, ROS topic) of a ros2 key, None for any other key."""
    parts = str(key).split("/")
    if len(parts) < 7 or parts[0] != "fleet" or parts[2] != ROS2 or parts[4] != "msg":
        return None
    return "/".join(parts[3:6]), "/" + "/".join(parts[6:])


class Parsed(NamedTuple):
    run: str
    kind: str  # 'robot', 'config', 'clock', 'tracker', 'supervisor'
    robot: str | None
    topic: str | None  # robot topic; 'alive' or 'events' for tracker/supervisor; 'tracker' for its config

    @property
    def is_events(self) -> bool:
        return self.topic == "events"


def try_parse(key: str) -> Parsed | None:
    """parse(key), or None for a key of no fleet form (a recorded topic, a stray sample)."""
    try:
        return parse(key)
    except BadKeyError:
        return None


def parse(key: str) -> Parsed:
    """Split a fleet key into its parts; raise BadKeyError for anything else."""
    parts = str(key).split("/")
    if len(parts) < 3 or parts[0] != "fleet" or not is_id(parts[1]):
        raise BadKeyError(f"not a fleet key: {key!r}")
    run, rest = parts[1], parts[2:]
    if len(rest) == 3 and rest[0] == "robot" and is_id(rest[1]) and rest[2] in ROBOT_TOPICS:
        return Parsed(run, "robot", rest[1], rest[2])
    if len(rest) == 3 and rest[:2] == ["config", "robot"] and is_id(rest[2]):
        return Parsed(run, "config", rest[2], None)
    if rest == ["clock"]:
        return Parsed(run, "clock", None, None)
    if rest == ["config", "tracker"]:
        return Parsed(run, "config", None, "tracker")
    if rest in (["tracker", "alive"], ["tracker", "events"]):
        return Parsed(run, "tracker", None, rest[1])
    if rest == ["supervisor", "events"]:
        return Parsed(run, "supervisor", None, "events")
    raise BadKeyError(f"not a fleet key: {key!r}")
