"""Every Zenoh key expression of a run, spelled in one place (DESIGN.md, "Keys").

    fleet/<run>/robot/<id>/{pose,position,truth,cmd,alive}
    fleet/<run>/config/robot/<id>, fleet/<run>/config/tracker
    fleet/<run>/tracker/alive
    fleet/<run>/clock
    fleet/<run>/events
"""

from __future__ import annotations

import re
from typing import NamedTuple

from fleet.errors import KeyError_

ID_RE = re.compile(r"^[A-Za-z0-9_-]+$")
ROBOT_TOPICS = ("pose", "position", "truth", "cmd", "alive")


def check_id(value: str, what: str = "robot id") -> str:
    """Return value if it is a valid id chunk ([A-Za-z0-9_-]+), else raise KeyError_."""
    if not isinstance(value, str) or not ID_RE.match(value):
        raise KeyError_(f"invalid {what} {value!r}: must match [A-Za-z0-9_-]+")
    return value


def root(run: str) -> str:
    return f"fleet/{check_id(run, 'run id')}"


def everything(run: str) -> str:
    """All keys of a run (what the recorder subscribes to)."""
    return f"{root(run)}/**"


def robot(run: str, rid: str, topic: str) -> str:
    if topic not in ROBOT_TOPICS:
        raise KeyError_(f"unknown robot topic {topic!r}")
    return f"{root(run)}/robot/{check_id(rid)}/{topic}"


def pose(run: str, rid: str) -> str:
    return robot(run, rid, "pose")


def position(run: str, rid: str) -> str:
    return robot(run, rid, "position")


def truth(run: str, rid: str) -> str:
    return robot(run, rid, "truth")


def cmd(run: str, rid: str) -> str:
    return robot(run, rid, "cmd")


def alive(run: str, rid: str) -> str:
    return robot(run, rid, "alive")


def all_robots(run: str, topic: str) -> str:
    """Wildcard over robots for one topic, e.g. every cmd (the tracker's subscription)."""
    if topic not in ROBOT_TOPICS:
        raise KeyError_(f"unknown robot topic {topic!r}")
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


def events(run: str) -> str:
    return f"{root(run)}/events"


def tracker_alive(run: str) -> str:
    return f"{root(run)}/tracker/alive"


class Parsed(NamedTuple):
    run: str
    kind: str  # 'robot', 'config', 'clock', 'events', 'tracker'
    robot: str | None
    topic: str | None


def parse(key: str) -> Parsed:
    """Split a fleet key into its parts; raise KeyError_ for anything else."""
    parts = str(key).split("/")
    if len(parts) < 3 or parts[0] != "fleet" or not ID_RE.match(parts[1]):
        raise KeyError_(f"not a fleet key: {key!r}")
    run, rest = parts[1], parts[2:]
    if len(rest) == 3 and rest[0] == "robot" and ID_RE.match(rest[1]) and rest[2] in ROBOT_TOPICS:
        return Parsed(run, "robot", rest[1], rest[2])
    if len(rest) == 3 and rest[:2] == ["config", "robot"] and ID_RE.match(rest[2]):
        return Parsed(run, "config", rest[2], None)
    if rest in (["clock"], ["events"]):
        return Parsed(run, rest[0], None, None)
    if rest == ["config", "tracker"]:
        return Parsed(run, "config", None, "tracker")
    if rest == ["tracker", "alive"]:
        return Parsed(run, "tracker", None, "alive")
    raise KeyError_(f"not a fleet key: {key!r}")
