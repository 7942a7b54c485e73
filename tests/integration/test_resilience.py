"""Router restarts and LAN-style deployment, with real processes."""

import json
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from fleet.wire import keys
from fleet.config_io import load_experiment
from fleet.run.config_service import ConfigService
from tests.integration.conftest import ROOT, Collector, small_experiment, write_config

RUN = "it"


@pytest.mark.slow
def test_agent_survives_a_router_restart(stack):
    sup = stack.open("supervisor")
    svc = ConfigService(sup, load_experiment(stack.config), RUN)
    stack.start_tracker("--wait-agents", "0")
    stack.start("agent-r1", "agents", "--run", RUN, "--id", "r1", "--credentials", str(stack.cred("robot-r1")),
                "--connect", stack.endpoint)
    cmds = Collector()
    sup.declare_subscriber(keys.cmd(RUN, "r1"), cmds)
    assert cmds.wait(lambda it: len(it) >= 10, 30), stack.logs()
    router = stack.children[0]
    router.proc.send_signal(signal.SIGKILL)
    router.proc.wait()
    Path(stack.endpoint.split("//", 1)[1]).unlink(missing_ok=True)
    n = len(cmds.items)
    stack.start_router()
    # every client reconnects and re-declares: commands flow again from the same agent process
    assert cmds.wait(lambda it: len(it) >= n + 20, 30), stack.logs()
    agent = next(c for c in stack.children if c.name == "agent-r1")
    assert agent.alive()
    svc.close()


@pytest.mark.slow
def test_lan_deploy_prints_commands_that_work_from_another_process(tmp_path):
    data = small_experiment("lan", topology="complete", duration_s=10.0, clock={"mode": "lockstep"},
                            robots={"count": 3, "random": {"area": [-1, 1, -1, 1], "min_separation": 0.3}})
    cfg = write_config(tmp_path, data)
    sup = subprocess.Popen([sys.executable, "-m", "fleet", "run", str(cfg), "--deploy", "lan", "--out",
                            str(tmp_path / "run"), "--listen", "tcp/127.0.0.1:0"],
                           cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    hosts = []
    try:
        cmds = []
        for line in sup.stdout:
            if line.strip().startswith("fleet "):
                cmds.append(line.split())
                if len(cmds) == 4:  # tracker + 3 agents
                    break
        assert [c[1] for c in cmds] == ["tracker", "agent", "agent", "agent"]
        for c in cmds:  # as each host would run them
            hosts.append(subprocess.Popen([sys.executable, "-m", "fleet", *c[1:]], cwd=tmp_path,
                                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        rest, _ = sup.communicate(timeout=120)
        assert sup.returncode == 0, rest
        summary = json.loads((tmp_path / "run" / "summary.json").read_text())
        assert summary["tracker_counts"]["ticks"] == 201
        for h in hosts:  # the agents leave by themselves once the tracker is gone
            assert h.wait(timeout=30) == 0
    finally:
        for p in [sup, *hosts]:
            if p.poll() is None:
                p.kill()
                p.wait()


def test_credentials_files_are_private(stack):
    for f in stack.secrets.iterdir():
        assert (f.stat().st_mode & 0o777) == 0o600, f
    assert stack.secrets.stat().st_mode & 0o077 == 0  # and the folder is the owner's only


def test_agent_stops_its_robot_when_its_own_pose_goes_stale_and_exits_0_on_sigterm(stack):
    from fleet.wire.messages import Pose, Position, encode

    sup = stack.open("supervisor")
    svc = ConfigService(sup, load_experiment(stack.config), RUN)  # realtime, stale_s 0.5 s
    agent = stack.start("agent-r1", "agents", "--run", RUN, "--id", "r1", "--credentials",
                        str(stack.cred("robot-r1")), "--connect", stack.endpoint)
    tr = stack.open("tracker")
    tokens = Collector()
    tr.liveliness().declare_subscriber(keys.alive(RUN, "r1"), tokens, history=True)
    assert tokens.wait(lambda it: len(it) >= 1, 20), stack.logs()
    cmds = Collector()
    tr.declare_subscriber(keys.cmd(RUN, "r1"), cmds)
    pose_pub = tr.declare_publisher(keys.pose(RUN, "r1"))
    pos_pubs = {j: tr.declare_publisher(keys.position(RUN, j)) for j in ("r2", "r5")}
    for k in range(5):
        t = k * 0.05
        for j, p in pos_pubs.items():
            p.put(encode(Position(seq=k, t=t, x=1.0 if j == "r2" else -1.0, y=0.5)))
        pose_pub.put(encode(Pose(seq=k, t=t, x=0.0, y=0.0, theta=0.0)))
        assert cmds.wait(lambda it, k=k: len(it) >= k + 1, 10)
    first = json.loads(cmds.items[0][1])
    assert first["seq"] == 0 and first["v"] == 0.2 and not first["safe"]
    # no more poses: after stale_s the agent publishes one safe stop
    assert cmds.wait(lambda it: any(json.loads(p)["safe"] for _k, p in it), 10)
    stop = next(json.loads(p) for _k, p in cmds.items if json.loads(p)["safe"])
    assert stop["v"] == 0.0 and stop["omega"] == 0.0
    agent.proc.send_signal(signal.SIGTERM)
    assert agent.proc.wait(timeout=10) == 0
    svc.close()


def test_agent_and_tracker_without_a_config_service_fail_clearly_with_exit_2(stack):
    for name, module, args in [
        ("agent-r1", "agents", ["--id", "r1", "--credentials", str(stack.cred("robot-r1"))]),
        ("tracker-noconf", "tracker_sim", ["--credentials", str(stack.cred("tracker"))]),
    ]:
        child = stack.start(name, module, "--run", RUN, *args, "--connect", stack.endpoint, "--config-timeout", "1")
        assert child.proc.wait(timeout=30) == 2
        log = child.log.read_text()
        assert "no config" in log and "Traceback" not in log, log
