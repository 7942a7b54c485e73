"""Access control and credentials of a run, generated from the experiment's graph (pure).

The router runs with ``default_permission: deny``. Flows are seen from the router: for a
client to *receive* a key it needs ingress ``declare_subscriber`` and egress ``put`` on it; to
*publish* it needs ingress ``put`` and egress ``declare_subscriber`` (writer-side filtering).
Subjects are ``robot-<id>``, ``tracker``, ``supervisor``: usrpwd usernames on loopback, the
common names of their certificates with mutual TLS. Every subject may learn of every
subscription of the run (egress declare_subscriber on fleet/<run>/**), which writer-side
filtering needs and which reveals no data. The router also caps what a participant can push
(payload_limits, rate_limits) and the credentials live in a fresh private folder per run.
"""

from __future__ import annotations

import json
import os
import secrets
from dataclasses import dataclass
from pathlib import Path

from fleet.wire import keys

SUPERVISOR = "supervisor"
TRACKER = "tracker"


def robot_user(rid: str) -> str:
    return f"robot-{keys.check_id(rid)}"


def relay_user(k: int) -> str:
    """The k-th relay router of a run (fleet.run.router: a mesh for runs of hundreds of robots)."""
    return f"relay-{int(k)}"


ALL_MESSAGES = ["put", "delete", "declare_subscriber", "query", "reply", "declare_queryable", "liveliness_token",
                "liveliness_query", "declare_liveliness_subscriber"]
MESH = "mesh.json"  # in a run's secrets folder: the zenoh ids of its main router and relays


def make_mesh(relays: int) -> dict:
    """Fresh random zenoh ids (128 bits, hex) for the main router and each relay of a run."""
    def zid() -> str:  # zenoh refuses an id with a leading 0: the top bit is set
        return format(secrets.randbits(128) | 1 << 127, "032x")

    return {"router": zid(), "relays": [zid() for _ in range(relays)]}


@dataclass(frozen=True)
class Credentials:
    user: str
    password: str

    def to_json(self) -> str:
        return json.dumps({"user": self.user, "password": self.password})


def make_credentials(users) -> dict[str, Credentials]:
    """A fresh random password per user (per run)."""
    return {u: Credentials(u, secrets.token_urlsafe(18)) for u in users}


def _rule(rid: str, messages, flows, key_exprs) -> dict:
    return {"id": rid, "messages": list(messages), "flows": list(flows), "permission": "allow",
            "key_exprs": sorted(set(key_exprs))}


def acl_config(run: str, ids, neighbours: dict[str, list[str]], match: str = "usernames",
               transport: str = "keys", relays=(), upstream: str | None = None) -> dict:
    """The router's access_control section for one run.

    neighbours maps each robot id to the ids it may see (its graph neighbours). match says how
    a subject is recognised: "usernames" (usrpwd) or "cert_common_names" (mutual TLS, CN).
    transport "view" (and so every sensing run, whose neighbours change each tick): a robot may
    read its own view and nothing else of the tracker's, so what it sees is what the tracker
    put in its view; "keys": its own pose and view and its neighbours' positions.

    A mesh (runs beyond one router's ~350 sessions): on the main router, ``relays`` lists
    (user, zenoh id) of each relay, which may carry anything of the run, since the relay
    enforces the same rules on its own robots; matched on its authenticated name *and* its id.
    On a relay, ``upstream`` is the main router's zenoh id: the relay dialled it, so no name
    is authenticated on that link and the id (random per run, known to no robot) is the subject.
    """
    if match not in ("usernames", "cert_common_names"):
        raise ValueError(f"unknown subject match {match!r}")
    rules, subjects, policies = [], [], []

    # Writer-side filtering: a publisher only sends if it has been told of a matching
    # subscriber, and the router aggregates subscriptions (the recorder's fleet/<run>/** covers
    # every other one). So every client may *learn of* any subscription in the run; what it
    # may send (ingress put) and receive (egress put) stays per key below.
    know_subscribers = _rule("know-subscribers", ["declare_subscriber"], ["egress"], [keys.everything(run)])
    rules.append(know_subscribers)

    def grant(subject: str, rule_list):
        subjects.append({"id": subject, match: [subject]})
        rule_list = [*rule_list]
        policies_rules = [know_subscribers["id"]]
        rules.extend(rule_list)
        policies_rules += [r["id"] for r in rule_list]
        policies.append({"id": f"p-{subject}", "subjects": [subject], "rules": policies_rules})

    everything = keys.everything(run)
    grant(SUPERVISOR, [
        _rule("supervisor-all", ALL_MESSAGES, ["ingress", "egress"], [everything]),
    ])
    robot_keys = [keys.all_robots(run, t) for t in ("pose", "position", "view", "truth")]
    cmds = keys.all_robots(run, "cmd")
    grant(TRACKER, [
        # publish poses, positions, views, truth, clock and events
        _rule("tracker-publish", ["put"], ["ingress"], robot_keys + [keys.clock(run), keys.tracker_events(run),
                                                                     keys.all_ros2(run)]),
        # receive every robot's command
        _rule("tracker-cmd-sub", ["declare_subscriber"], ["ingress"], [cmds]),
        _rule("tracker-cmd-in", ["put"], ["egress"], [cmds]),
        # hear the supervisor's events: its 'stop' ends a tracker on another host
        _rule("tracker-supervisor-sub", ["declare_subscriber"], ["ingress"], [keys.supervisor_events(run)]),
        _rule("tracker-supervisor-in", ["put"], ["egress"], [keys.supervisor_events(run)]),
        _rule("tracker-config", ["query"], ["ingress"], [keys.tracker_config(run)]),
        _rule("tracker-config-reply", ["reply"], ["egress"], [keys.tracker_config(run)]),
        _rule("tracker-presence", ["liveliness_token", "liveliness_query", "declare_liveliness_subscriber"],
              ["ingress", "egress"], [keys.all_robots(run, "alive"), keys.tracker_alive(run)]),
    ])
    for rid in ids:
        user = robot_user(rid)
        receive = [keys.view(run, rid)] + ([] if transport == "view" else
                                           [keys.pose(run, rid)] + [keys.position(run, j) for j in neighbours[rid]])
        grant(user, [
            # receive own pose, own view and neighbours' positions: subscribe in, data out; never publish them
            _rule(f"{user}-subscribe", ["declare_subscriber"], ["ingress"], receive),
            _rule(f"{user}-receive", ["put"], ["egress"], receive),
            # publish own cmd and events, nothing else
            _rule(f"{user}-publish", ["put"], ["ingress"], [keys.cmd(run, rid), keys.robot_events(run, rid)]),
            # fetch own config
            _rule(f"{user}-config", ["query"], ["ingress"], [keys.agent_config(run, rid)]),
            _rule(f"{user}-config-reply", ["reply"], ["egress"], [keys.agent_config(run, rid)]),
            # own liveliness token only
            _rule(f"{user}-alive", ["liveliness_token"], ["ingress"], [keys.alive(run, rid)]),
            # see whether the tracker is up (agents leave when the run is over)
            _rule(f"{user}-tracker", ["declare_liveliness_subscriber", "liveliness_query"], ["ingress"],
                  [keys.tracker_alive(run)]),
            _rule(f"{user}-tracker-token", ["liveliness_token"], ["egress"], [keys.tracker_alive(run)]),
        ])
    carriers = [({"id": user, match: [user], "zids": [zid]}) for user, zid in relays]
    if upstream is not None:
        carriers.append({"id": "upstream", "zids": [upstream]})
    if carriers:
        rules.append(_rule("mesh-all", ALL_MESSAGES,
                           ["ingress", "egress"], [everything]))
    for subject in carriers:
        subjects.append(subject)
        policies.append({"id": f"p-{subject['id']}", "subjects": [subject["id"]], "rules": ["mesh-all"]})
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects,
            "policies": policies}


# Router-side caps on what a participant can push into a run (and so into its recording).
EVENT_HZ = 20.0  # per robot events key: lifecycle and warnings, a few a second at most
# per robot cmd key: one per tick. Zenoh's downsampling drops whatever follows the last put by
# less than 1/freq, so the cap must sit far above the fastest lockstep: ticks there follow each
# other within a millisecond (the bare zenoh loop does ~1 700 a second), and a cap of 1 kHz
# dropped the answer of a robot that was last to answer one tick and first the next, which
# broke lockstep determinism. 20 kHz still bounds a flooding robot.
CMD_HZ = 20_000.0


MAX_ROBOTS = 500  # robots.count's bound: a view lists at most this many neighbours


def payload_limits(run: str) -> list[dict]:
    """The router's low_pass_filter: puts larger than a key's bound are dropped at ingress."""
    from fleet.wire.messages import MAX_BYTES, MAX_EVENT_BYTES, view_bytes

    data = [keys.all_robots(run, t) for t in ("pose", "position", "truth", "cmd")] + [keys.clock(run),
                                                                                       keys.all_ros2(run)]
    events = [keys.all_robots(run, "events"), keys.tracker_events(run), keys.supervisor_events(run)]
    return [
        {"id": "size-data", "messages": ["put"], "flows": ["ingress"], "key_exprs": data, "size_limit": MAX_BYTES},
        {"id": "size-views", "messages": ["put"], "flows": ["ingress"], "key_exprs": [keys.all_robots(run, "view")],
         "size_limit": view_bytes(MAX_ROBOTS)},
        {"id": "size-events", "messages": ["put"], "flows": ["ingress"], "key_exprs": events,
         "size_limit": MAX_EVENT_BYTES},
    ]


def rate_limits(run: str, ids) -> list[dict]:
    """The router's downsampling: each robot's events and cmd keys capped at ingress, one rule
    per key (so one robot's flood never eats another's budget)."""
    rules = []
    for rid in ids:
        rules.append({"key_expr": keys.robot_events(run, rid), "freq": EVENT_HZ})
        rules.append({"key_expr": keys.cmd(run, rid), "freq": CMD_HZ})
    return [{"id": "rate-robots", "messages": ["put"], "flows": ["ingress"], "rules": rules}]


DICTIONARY = "router-users.txt"


def write_secret(path: Path, text: str) -> Path:
    """Write a file readable by its owner only (0600), created with that mode (never reused)."""
    path = Path(path)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o600)
    with os.fdopen(fd, "w") as f:
        f.write(text)
    return path


def check_private(folder: Path) -> None:
    """Refuse a secrets folder anyone but us could have written or read (StartupError)."""
    from fleet.errors import StartupError

    folder = Path(folder)
    st = folder.lstat()
    if folder.is_symlink() or not folder.is_dir():
        raise StartupError(f"{folder}: secrets folder is not a plain folder")
    if st.st_uid != os.geteuid() or st.st_mode & 0o077:
        raise StartupError(f"{folder}: secrets folder is not private (mode {st.st_mode & 0o777:o}, "
                           f"owner uid {st.st_uid}); refusing credentials planted there")
    for f in folder.rglob("*"):
        fs = f.lstat()
        if f.is_symlink() or fs.st_uid != os.geteuid() or fs.st_mode & 0o077:
            raise StartupError(f"{f}: credentials file is not private (mode {fs.st_mode & 0o777:o}); refusing it")


def make_private_dir(folder: Path) -> Path:
    """A new folder only its owner can enter (0700 whatever the umask); one that already
    exists is refused (FileExistsError), never reused."""
    folder = Path(folder)
    folder.parent.mkdir(parents=True, exist_ok=True)
    os.mkdir(folder, 0o700)
    folder.chmod(0o700)
    return folder


def write_run_secrets(folder: Path, creds: dict[str, Credentials]) -> tuple[Path, dict[str, Path]]:
    """The router's usrpwd dictionary and one credentials file per user (all 0600) in a new
    private folder (make_private_dir)."""
    folder = make_private_dir(folder)
    dictionary = write_secret(folder / DICTIONARY, "".join(f"{c.user}:{c.password}\n" for c in creds.values()))
    files = {u: write_secret(folder / f"{u}.cred.json", c.to_json()) for u, c in creds.items()}
    return dictionary, files


def read_credentials(path) -> Credentials:
    data = json.loads(Path(path).read_text())
    return Credentials(str(data["user"]), str(data["password"]))
