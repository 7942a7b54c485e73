"""A real fleet router and tracker process; clients with generated credentials (issue: ACL)."""

import json
import threading

import pytest
import zenoh

from fleet.wire import keys
from fleet.wire.messages import Cmd, encode
from tests.integration.conftest import Collector

RUN = "it"
# every test on `stack` runs twice: robots on the main router, and robots behind a relay router
# (fleet run's mesh for hundreds of robots), which must enforce the same rules
both = pytest.mark.parametrize("stack", ["router", "relay"], indirect=True)
# robot r1 on the 5-ring r1~r2~r3~r4~r5~r1 sees r2 and r5, never r3 or r4


@both
@pytest.mark.slow
def test_robot_sees_own_pose_and_neighbours_only_even_with_wildcards(stack):
    stack.start_tracker("--wait-agents", "0")
    s = stack.open("robot-r1")
    own, mine, wild, everything, pos3 = Collector(), Collector(), Collector(), Collector(), Collector()
    subs = [s.declare_subscriber(keys.pose(RUN, "r1"), own),
            s.declare_subscriber(keys.position(RUN, "r2"), mine),
            s.declare_subscriber(keys.position(RUN, "r5"), mine),
            s.declare_subscriber(keys.all_robots(RUN, "position"), wild),
            s.declare_subscriber(keys.everything(RUN), everything),
            s.declare_subscriber(keys.position(RUN, "r3"), pos3),
            s.declare_subscriber("**", everything)]
    assert own.wait(lambda it: len(it) >= 20, 20), stack.logs()
    assert mine.wait(lambda it: {k for k, _ in it} == {keys.position(RUN, "r2"), keys.position(RUN, "r5")}, 10)
    assert wild.wait(lambda it: len(it) >= 20, 10)
    # while r1 has seen 20+ poses, the tracker has published r3's position and r2's truth as often
    allowed = {keys.pose(RUN, "r1"), keys.position(RUN, "r2"), keys.position(RUN, "r5")}
    assert wild.keys() <= allowed
    assert everything.keys() <= allowed, everything.keys() - allowed
    assert pos3.items == []
    pose = json.loads(own.items[-1][1])
    assert {"x", "y", "theta", "cov", "t", "seq"} <= set(pose)
    position = json.loads(mine.items[-1][1])
    assert "theta" not in position  # neighbours never carry a heading
    for sub in subs:
        sub.undeclare()


@pytest.fixture
def view_stack(tmp_path, request):
    from tests.integration.conftest import Stack, small_experiment, write_config

    s = Stack(tmp_path, write_config(tmp_path, small_experiment(tracker={"transport": "view"})), RUN)
    s.start_router()
    yield s
    s.close()


@pytest.mark.slow
def test_transport_view_reaches_its_robot_only(view_stack):
    """Transport 'view': r1 gets its own view (its pose and r2's and r5's positions), nothing
    of anybody else's, whatever it subscribes to; nor may it publish one."""
    view_stack.start_tracker("--wait-agents", "0")
    s = view_stack.open("robot-r1")
    own, other, everything = Collector(), Collector(), Collector()
    subs = [s.declare_subscriber(keys.view(RUN, "r1"), own), s.declare_subscriber(keys.view(RUN, "r3"), other),
            s.declare_subscriber(keys.everything(RUN), everything), s.declare_subscriber("**", everything)]
    assert own.wait(lambda it: len(it) >= 20, 20), view_stack.logs()
    assert other.items == [] and everything.keys() <= {keys.view(RUN, "r1")}, everything.keys()
    view = json.loads(own.items[-1][1])
    assert {e["id"] for e in view["seen"]} == {"r2", "r5"} and not any("theta" in e for e in view["seen"])
    sup = view_stack.open("supervisor")
    watch = Collector()
    sup.declare_subscriber(keys.view(RUN, "r2"), watch)
    fake = s.declare_publisher(keys.view(RUN, "r2"))
    assert watch.wait(lambda it: len(it) >= 5, 10)  # the tracker's views arrive ...
    before = len(watch.items)
    for _ in range(50):
        fake.put(b'{"ver":1,"seq":0,"t":0.0,"x":9,"y":9,"theta":0,"seen":[]}')
    assert watch.wait(lambda it: len(it) >= before + 10, 10)
    assert all(json.loads(p)["x"] != 9 for _k, p in watch.items)  # ... r1's forgery never does
    # with views a robot reads nothing else of the tracker's kind: a pose or a position put on
    # the bus (here by the supervisor, who may) never reaches r1, so it sees only its view
    leak = [sup.declare_publisher(keys.pose(RUN, "r1")), sup.declare_publisher(keys.position(RUN, "r2"))]
    for _ in range(20):
        for pub in leak:
            pub.put(b'{"ver":1,"seq":0,"t":0.0,"x":9,"y":9}')
    seen = len(own.items)
    assert own.wait(lambda it: len(it) >= seen + 10, 10)
    # r1's own forgeries on r2's view reach r1's own subscribers inside its session (no router
    # involved); nothing of the tracker's r2 view, and no pose or position, ever does
    assert everything.keys() <= {keys.view(RUN, "r1"), keys.view(RUN, "r2")}, everything.keys()
    assert all(json.loads(p)["x"] == 9 for k, p in everything.items if k == keys.view(RUN, "r2"))
    for sub in subs:
        sub.undeclare()


@pytest.mark.slow
def test_the_proximity_sensor_tells_a_robot_only_of_robots_within_range(tmp_path):
    """Safety on: r1's view lists its ring neighbours (seen) and, as its proximity sensor, the
    robots within safety.range that are not neighbours (near): r3 at 0.5 m. r4, 4.2 m away and
    no neighbour, never appears in anything r1 receives, and no entry carries a heading."""
    from tests.integration.conftest import Stack, small_experiment, write_config

    poses = [{"x": 0.0, "y": 0.0, "theta": 0.0}, {"x": 1.5, "y": 0.0, "theta": 0.0}, {"x": 0.0, "y": 0.5, "theta": 0.0},
             {"x": 3.0, "y": 3.0, "theta": 0.0}, {"x": -1.5, "y": 0.0, "theta": 0.0}]
    exp = small_experiment(robots={"count": 5, "radius": 0.15, "poses": poses}, safety={"enabled": True, "range": 0.6})
    st = Stack(tmp_path, write_config(tmp_path, exp), RUN)
    st.start_router()
    try:
        st.start_tracker("--wait-agents", "0")
        s = st.open("robot-r1")
        own, everything = Collector(), Collector()
        subs = [s.declare_subscriber(keys.view(RUN, "r1"), own), s.declare_subscriber("**", everything)]
        assert own.wait(lambda it: len(it) >= 20, 20), st.logs()
        for _key, payload in own.items:
            view = json.loads(payload)
            assert [e["id"] for e in view["seen"]] == ["r2", "r5"]
            assert [e["id"] for e in view["near"]] == ["r3"]
            assert not any("theta" in e for e in view["seen"] + view["near"])
        assert everything.keys() <= {keys.view(RUN, "r1")}, everything.keys()
        assert not any(b'"r4"' in p for _k, p in everything.items)
        for sub in subs:
            sub.undeclare()
    finally:
        st.close()


def only_own_commands_pass(r1: zenoh.Session, seen: Collector) -> bool:
    """r1 sends its own commands and forged ones of r2's until the supervisor (seen) has 20:
    True if every one that reached it was r1's own."""
    p_own = r1.declare_publisher(keys.cmd(RUN, "r1"))
    p_spoof = r1.declare_publisher(keys.cmd(RUN, "r2"))
    for k in range(200):
        p_spoof.put(encode(Cmd(t=0.0, seq=k, v=0.2, omega=1.0)))
        p_own.put(encode(Cmd(t=0.0, seq=k, v=0.2, omega=0.5)))
        if seen.wait(lambda it: len(it) >= 20, 0.01):
            break
    return seen.wait(lambda it: len(it) >= 20, 10) and seen.keys() == {keys.cmd(RUN, "r1")}


@both
def test_spoofed_command_is_blocked_and_own_command_passes(stack):
    stack.start_tracker("--wait-agents", "0")
    sup = stack.open("supervisor")
    seen = Collector()
    sup.declare_subscriber(keys.all_robots(RUN, "cmd"), seen)
    r1 = stack.open("robot-r1")
    assert only_own_commands_pass(r1, seen)
    # also refused: a liveliness token for another robot, a fake position of its neighbour r2
    # (which r3, r2's other neighbour, would otherwise receive), a put on its own pose
    r3 = stack.open("robot-r3")
    fake = Collector()
    r3.declare_subscriber(keys.position(RUN, "r2"), fake)
    spoof_token = r1.liveliness().declare_token(keys.alive(RUN, "r2"))  # kept: a dropped token is undeclared
    for _ in range(20):
        r1.put(keys.position(RUN, "r2"), b'{"seq": 0, "t": 0, "x": 9, "y": 9}')
        r1.put(keys.pose(RUN, "r1"), b"{}")
    tokens = Collector()
    sup.liveliness().declare_subscriber(keys.all_robots(RUN, "alive"), tokens, history=True)
    own_token = r1.liveliness().declare_token(keys.alive(RUN, "r1"))
    assert tokens.wait(lambda it: any(k == keys.alive(RUN, "r1") for k, _ in it), 10)
    assert tokens.keys() == {keys.alive(RUN, "r1")}
    assert fake.wait(lambda it: len(it) >= 10, 10)  # the tracker's real positions of r2 arrive
    assert all(b'"x": 9' not in p and b'"x":9' not in p for _k, p in fake.items)
    own_token.undeclare()
    spoof_token.undeclare()


@both
def test_config_query_of_another_robot_gets_nothing(stack):
    from fleet.config_io import load_experiment
    from fleet.run.config_service import ConfigService
    from fleet.wire.transport import fetch

    sup = stack.open("supervisor")
    svc = ConfigService(sup, load_experiment(stack.config), RUN)
    r1 = stack.open("robot-r1")
    assert json.loads(fetch(r1, keys.agent_config(RUN, "r1"), 10))["neighbours"] == ["r2", "r5"]
    assert fetch(r1, keys.agent_config(RUN, "r2"), 1.0) is None
    svc.close()


@both
@pytest.mark.parametrize("user,password", [("robot-r1", "wrong"), ("nobody", "x"), (None, None)])
def test_wrong_or_missing_credentials_are_refused(stack, user, password):
    with pytest.raises(zenoh.ZError):
        stack.open(user, password, timeout_ms=1500)


@both
@pytest.mark.slow
def test_malformed_commands_are_dropped_and_counted_tracker_keeps_running(stack):
    tracker = stack.start_tracker("--wait-agents", "0")
    sup = stack.open("supervisor")
    events, clock = Collector(), Collector()
    sup.declare_subscriber(keys.tracker_events(RUN), events)
    sup.declare_subscriber(keys.clock(RUN), clock)
    assert clock.wait(lambda it: len(it) >= 2, 20), stack.logs()
    r1 = stack.open("robot-r1")
    # express: each put its own frame (two puts batched into one frame reach the router at one
    # instant, under its per-key cap (acl.CMD_HZ), and it rightly drops the second: on a loaded
    # CI machine the tracker counted fewer than were sent)
    pub = r1.declare_publisher(keys.cmd(RUN, "r1"), express=True)
    bad = [b"garbage", b'{"t": 0, "seq": 0, "v": NaN, "omega": 0}', b'{"t": 0, "seq": 0, "v": 0.1}',
           b'{"t": 0, "seq": 0, "v": 0.1, "omega": 0.2, "extra": 1}', b"\xff\xfe",
           # lax types are malformed too: no coercion, no duplicate keys
           b'{"t": 0, "seq": 0, "v": "0.1", "omega": 0.2}', b'{"t": 0, "seq": 0, "v": true, "omega": 0.2}',
           b'{"t": 0, "seq": 0, "v": 0.1, "omega": 0.2, "safe": "yes"}',
           b'{"t": 0, "seq": 0, "v": 0.1, "omega": 0.2, "omega": 1.5}',
           # nesting past json.loads' recursion limit (1.5 KB, under the router's size cap): it
           # raised RecursionError past the decoder and killed the tracker
           b"[" * 1500, b'{"t": ' + b"[" * 1400 + b"]" * 1400 + b"}"]

    def malformed(items):
        for _k, payload in items:
            ev = json.loads(payload)
            if ev.get("counts", {}).get("cmd_malformed", 0) >= len(bad):
                return True
        return False

    pace = threading.Event()
    for b in bad:
        pub.put(b)
        pace.wait(0.05)  # the sender's rate, far under the router's cap per cmd key (not a synchronisation)
    assert events.wait(malformed, 15), events.items[-3:]
    n = len(clock.items)
    assert clock.wait(lambda it: len(it) >= n + 10, 10)  # still ticking
    assert tracker.alive()


@pytest.mark.parametrize("stack", ["relay"], indirect=True)
@pytest.mark.slow
def test_a_robot_claiming_the_main_routers_zenoh_id_on_a_relay_gains_nothing(stack):
    """The relay knows the main router by its zenoh id alone (it dialled it). A robot that
    presents that id (as if it had read the secrets folder) must not get the main router's
    rights: while the main router is linked the id is taken, and its own name still binds it."""
    from fleet.run.router import read_mesh
    from fleet.wire import acl, transport

    stack.start_tracker("--wait-agents", "0")
    sup = stack.open("supervisor")
    seen = Collector()
    sup.declare_subscriber(keys.all_robots(RUN, "cmd"), seen)
    honest = Collector()
    stack.open("robot-r1").declare_subscriber(keys.pose(RUN, "r1"), honest)
    assert honest.wait(lambda it: len(it) >= 5, 20), stack.logs()  # the relay is linked upstream
    cfg = transport.client_config([stack.relay_endpoint], acl.read_credentials(stack.cred("robot-r1")), timeout_ms=3000)
    cfg.insert_json5("id", json.dumps(read_mesh(stack.secrets)["router"]))
    try:
        impostor = zenoh.open(cfg)
    except zenoh.ZError:
        return  # refused outright
    stack.sessions.append(impostor)
    stolen = Collector()
    impostor.declare_subscriber(keys.all_robots(RUN, "pose"), stolen)
    assert only_own_commands_pass(impostor, seen)
    assert stolen.keys() <= {keys.pose(RUN, "r1")}
