"""The generated access control follows the graph (pure; the networked proof is in
tests/integration/test_access_control.py)."""

from fleet.wire import acl, keys


def rules_of(cfg, user):
    policy = next(p for p in cfg["policies"] if p["subjects"] == [user])
    by_id = {r["id"]: r for r in cfg["rules"]}
    return [by_id[r] for r in policy["rules"]]


def allowed(cfg, user, message, flow):
    return {k for r in rules_of(cfg, user) if message in r["messages"] and flow in r["flows"] for k in r["key_exprs"]}


def test_robot_rules_follow_its_neighbours():
    cfg = acl.acl_config("x", ["a", "b", "c"], {"a": ["b"], "b": ["a", "c"], "c": ["b"]})
    assert cfg["default_permission"] == "deny" and cfg["enabled"]
    # what robot a may receive and send
    assert allowed(cfg, "robot-a", "put", "egress") == {keys.pose("x", "a"), keys.view("x", "a"),
                                                        keys.position("x", "b")}
    # views: each robot reads its own only, only the tracker writes them
    for user in ("robot-a", "robot-b", "robot-c"):
        assert not any(k.endswith("/view") for k in allowed(cfg, user, "put", "ingress"))
        assert {k for k in allowed(cfg, user, "declare_subscriber", "ingress") if k.endswith("/view")} == {
            keys.view("x", user.removeprefix("robot-"))}
    assert keys.all_robots("x", "view") in allowed(cfg, "tracker", "put", "ingress")
    # its own cmd and its own events key: no other source's events (provenance is the key)
    assert allowed(cfg, "robot-a", "put", "ingress") == {keys.cmd("x", "a"), keys.robot_events("x", "a")}
    assert keys.tracker_events("x") in allowed(cfg, "tracker", "put", "ingress")
    assert not any(k.endswith("/events") and k != keys.tracker_events("x")
                   for k in allowed(cfg, "tracker", "put", "ingress"))
    assert allowed(cfg, "robot-a", "liveliness_token", "ingress") == {keys.alive("x", "a")}
    assert allowed(cfg, "robot-a", "query", "ingress") == {keys.agent_config("x", "a")}
    assert keys.position("x", "c") not in allowed(cfg, "robot-a", "declare_subscriber", "ingress")
    # no robot may receive truth
    for user in ("robot-a", "robot-b", "robot-c"):
        assert not any("truth" in k for k in allowed(cfg, user, "put", "egress"))


def test_with_views_a_robot_reads_its_own_view_and_nothing_else_of_the_trackers():
    """Transport view (every sensing run): no pose or position key is readable by a robot, so
    what it sees is exactly what the tracker lists in its view."""
    cfg = acl.acl_config("x", ["a", "b", "c"], {"a": ["b", "c"], "b": ["a", "c"], "c": ["a", "b"]},
                         transport="view")
    for user in ("robot-a", "robot-b", "robot-c"):
        rid = user.removeprefix("robot-")
        for message, flow in (("put", "egress"), ("declare_subscriber", "ingress")):
            assert allowed(cfg, user, message, flow) == {keys.view("x", rid)}
    # no robot may receive truth
    for user in ("robot-a", "robot-b", "robot-c"):
        assert not any("truth" in k for k in allowed(cfg, user, "put", "egress"))


def test_credentials_are_random_per_user():
    c = acl.make_credentials(["u", "v"])
    assert c["u"].password != c["v"].password and len(c["u"].password) >= 20


def test_router_caps_cover_every_published_key_and_each_robot_separately():
    lpf = acl.payload_limits("x")
    capped = {k for f in lpf for k in f["key_exprs"]}
    for k in (keys.all_robots("x", "cmd"), keys.all_robots("x", "events"), keys.tracker_events("x"),
              keys.supervisor_events("x"), keys.clock("x")):
        assert k in capped
    assert all(f["flows"] == ["ingress"] and f["messages"] == ["put"] for f in lpf)
    rules = acl.rate_limits("x", ["a", "b"])[0]["rules"]
    assert {r["key_expr"] for r in rules} == {keys.robot_events("x", "a"), keys.robot_events("x", "b"),
                                              keys.cmd("x", "a"), keys.cmd("x", "b")}


def test_the_cmd_rate_cap_never_drops_a_lockstep_answer():
    # downsampling drops a put that follows the key's last one by less than 1/freq: two answers
    # of one robot can be as close as one tick of the fastest lockstep (the bare zenoh loop runs
    # ~1 700 ticks a second here, ~0.6 ms); the cap must leave a wide margin below that interval
    cmd_rules = [r for r in acl.rate_limits("x", ["a"])[0]["rules"] if r["key_expr"] == keys.cmd("x", "a")]
    assert 1.0 / cmd_rules[0]["freq"] <= 0.1e-3


def test_mesh_subjects_bind_relays_by_name_and_id_and_the_upstream_by_id():
    nb = {"a": ["b"], "b": ["a"]}
    mesh = acl.make_mesh(2)
    assert len({mesh["router"], *mesh["relays"]}) == 3
    assert all(len(z) == 32 and z[0] != "0" for z in (mesh["router"], *mesh["relays"]))  # zenoh refuses a leading 0
    main = acl.acl_config("x", ["a", "b"], nb, relays=[(acl.relay_user(k), z) for k, z in enumerate(mesh["relays"])])
    subjects = {s["id"]: s for s in main["subjects"]}
    assert subjects["relay-1"] == {"id": "relay-1", "usernames": ["relay-1"], "zids": [mesh["relays"][1]]}
    assert allowed(main, "relay-0", "put", "ingress") == {keys.everything("x")}
    relay = acl.acl_config("x", ["a", "b"], nb, upstream=mesh["router"])
    assert {s["id"]: s for s in relay["subjects"]}["upstream"] == {"id": "upstream", "zids": [mesh["router"]]}
    # the robots' own rules are the same on a relay as on the main router
    plain = acl.acl_config("x", ["a", "b"], nb)
    for user in ("robot-a", "robot-b"):
        assert rules_of(relay, user) == rules_of(plain, user) == rules_of(main, user)
    assert "mesh-all" not in {r["id"] for r in plain["rules"]}


def test_only_the_supervisor_may_say_stop_and_the_tracker_hears_it():
    # the supervisor's 'stop' on supervisor/events ends a tracker on another host: the tracker
    # may subscribe there and receive it; no robot may put there (nor subscribe)
    cfg = acl.acl_config("x", ["a", "b"], {"a": ["b"], "b": ["a"]})
    ev = keys.supervisor_events("x")
    assert ev in allowed(cfg, acl.TRACKER, "declare_subscriber", "ingress")
    assert ev in allowed(cfg, acl.TRACKER, "put", "egress")
    assert ev not in allowed(cfg, acl.TRACKER, "put", "ingress")
    for user in ("robot-a", "robot-b"):
        assert ev not in allowed(cfg, user, "put", "ingress") and ev not in allowed(cfg, user, "put", "egress")
