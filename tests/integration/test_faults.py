"""The short fault-injection run: real runs, agents SIGKILLed and SIGSTOPped on a
fixed schedule, the invariants of fleet.analysis.invariants checked against the recording.
`python -m bench.faults` runs seeded random schedules of the same."""

import pytest

from bench.faults import Fault, check, experiment, run
from fleet.analysis import invariants as inv
from fleet.config_io import parse_experiment

pytestmark = pytest.mark.integration


def held(res):
    return {name: ok for name, (ok, _what) in res.items()}, {name: what for name, (_ok, what) in res.items()}


@pytest.mark.slow
def test_lockstep_through_stalls_and_a_kill_keeps_every_invariant(tmp_path):
    cfg = experiment("lockstep", duration_s=40.0)
    exp = parse_experiment(cfg)
    ref = run(cfg, tmp_path / "reference", [])
    assert ref["code"] == 0, ref["out"]
    reference = inv.read_motion(ref["folder"] / "run.mcap")
    assert held(check(ref, exp, reference))[0] == {"complete": True, "motion": True, "determinism": True,
                                                   "counted": True, "clean": True}
    # a stall shorter than tick_timeout_s (2 s) costs lockstep nothing; a longer one opens ticks
    faults = [Fault(0.5, "stop", "agent-r2", 0.5), Fault(1.5, "stop", "agent-r3", 2.6), Fault(3.0, "kill", "agent-r4"),
              Fault(5.0, "kill", "router")]  # restarted by the supervisor; the tick is replayed
    r = run(cfg, tmp_path / "faulted", faults)
    assert r["done"] == faults, r["out"]  # every fault landed while the run went on
    ok, what = held(check(r, exp, reference))
    assert all(ok.values()), what
    m = inv.read_motion(r["folder"] / "run.mcap")
    opened = inv.open_ticks(m, exp.robots.id_list())
    assert opened, "the 2.6 s stall and the kill must leave ticks without an answer"
    part = inv.first_divergence(m, reference)
    assert part is not None and part >= (opened[0] + 1) / exp.tracker.pose_hz - 1e-9
    assert r["code"] == 1 and "agent-r4 exited with code -9" in r["out"]


@pytest.mark.slow
def test_realtime_through_a_stall_and_a_kill_keeps_every_invariant(tmp_path):
    cfg = experiment("realtime", duration_s=15.0)
    exp = parse_experiment(cfg)
    faults = [Fault(2.0, "stop", "agent-r2", 2.0), Fault(5.0, "kill", "agent-r4")]
    r = run(cfg, tmp_path / "faulted", faults)
    assert r["done"] == faults, r["out"]
    ok, what = held(check(r, exp))
    assert all(ok.values()), what
    assert "link gap   r2" in r["out"] and r["code"] == 1, r["out"]
    # one verdict: fleet analyze, from the file alone, fails it for real time as the run did
    import json

    from fleet.analysis.report import analyze

    summary = json.loads((r["folder"] / "summary.json").read_text())
    stale = [f for f in summary["failures"] if f.startswith("not real time")]
    assert stale and [f for f in analyze(r["folder"] / "run.mcap")["failures"] if f.startswith("not real time")] == stale


def test_the_motion_invariant_catches_a_robot_that_drove_itself(tmp_path):
    """The check itself can fail: a truth sample moving with no command behind it."""
    from fleet.wire.messages import Cmd, Truth

    exp = parse_experiment(experiment("lockstep"))
    m = inv.Motion(truth={"r1": [Truth(t=0.05, x=0, y=0, theta=0, v=0.0, omega=0.0),
                                 Truth(t=0.10, x=0, y=0, theta=0, v=0.2, omega=0.1),
                                 Truth(t=0.15, x=0, y=0, theta=0, v=0.2, omega=0.1),
                                 Truth(t=0.70, x=0, y=0, theta=0, v=0.2, omega=0.1)]},
                   cmds={"r1": [Cmd(t=0.05, seq=1, v=0.2, omega=0.1)]}, ticks={0, 1, 2, 3}, in_time={("r1", 1)})
    # sanctioned at 0.10 and 0.15; at 0.70 the command is 0.65 s old, past the 0.5 s watchdog
    assert inv.unsanctioned_motion(m, exp) == [("r1", 0.70)]
    m.truth["r1"][1] = Truth(t=0.10, x=0, y=0, theta=0, v=0.3, omega=0.1)  # not what was said
    assert inv.unsanctioned_motion(m, exp) == [("r1", 0.10), ("r1", 0.70)]
    # tick 0 has no answer, tick 2 none either: both are open; tick 1 was answered in time
    assert inv.open_ticks(m, ["r1"]) == [0, 2]
