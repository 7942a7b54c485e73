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
    assert allowed(cfg, "robot-a", "put", "egress") == {keys.pose("x", "a"), keys.position("x", "b")}
    assert allowed(cfg, "robot-a", "put", "ingress") == {keys.cmd("x", "a"), keys.events("x")}
    assert allowed(cfg, "robot-a", "liveliness_token", "ingress") == {keys.alive("x", "a")}
    assert allowed(cfg, "robot-a", "query", "ingress") == {keys.agent_config("x", "a")}
    assert keys.position("x", "c") not in allowed(cfg, "robot-a", "declare_subscriber", "ingress")
    # no robot may receive truth
    for user in ("robot-a", "robot-b", "robot-c"):
        assert not any("truth" in k for k in allowed(cfg, user, "put", "egress"))


def test_credentials_are_random_per_user():
    c = acl.make_credentials(["u", "v"])
    assert c["u"].password != c["v"].password and len(c["u"].password) >= 20
