"""Five real agent processes, a tracker and a router reproduce the paper's formations."""

import json
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
import zenoh

from fleet.wire import keys, transport
from fleet.analysis.report import load
from fleet.config_io import load_experiment, with_overrides
from fleet.sim import simulate
from tests.integration.conftest import ROOT, Collector, fleet_run

PAPER = ROOT / "configs" / "paper"


def variant(tmp_path, name, **over):
    data = yaml.safe_load((PAPER / name).read_text())
    for k, v in over.items():
        data[k] = {**data[k], **v} if isinstance(v, dict) and isinstance(data.get(k), dict) else v
    p = tmp_path / name
    p.write_text(yaml.safe_dump(data))
    return p


def sim_reference(cfg_path, truth_hz, duration_s=None):
    exp = load_experiment(cfg_path)
    exp = with_overrides(exp, integrator="zoh", dt_s=1.0 / exp.tracker.pose_hz, record={"truth_hz": truth_hz},
                         duration_s=duration_s or exp.duration_s)
    return simulate(exp)


def run_beside_sim(tmp_path, cfg, *flags):
    """fleet run of cfg (lockstep), and fleet sim's reference of it over as long as the run went
    (a run that stops on its pass ends early): (console output, summary, reference, largest
    distance between their truths over the run [m])."""
    out = fleet_run([str(cfg), "--out", str(tmp_path / "run"), *flags], timeout=600)
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-2000:]
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    run = load(tmp_path / "run" / "run.mcap")
    ref = sim_reference(cfg, 20.0, float(run.t[-1]))
    assert np.array_equal(run.t, ref.t)
    return out, summary, ref, float(np.max(np.linalg.norm(run.xy - ref.xy, axis=-1)))


# each run stops once the strict criterion has held (fleet sim, noise off: settled at 185.3,
# 85.5 and 4.7 s, then held 5 s); its duration bounds how long that may take
@pytest.mark.parametrize("fig,duration_s,expect,tol", [
    # the bearing-only laws (19), (24) see exactly what fleet sim computes: equal to rounding
    ("fig11_ring_avoidance.yaml", 240.0, "ring polygon {5/", 1e-9),
    ("fig08_circle_complete.yaml", 110.0, "circle r=1.0", 1e-9),
    # (18) needs optical flow and loom, which agents estimate from positions (least squares over
    # a window): close to fleet sim's exact values, not equal
    ("fig12_parallel_vision.yaml", 20.0, "parallel", 0.05),
])
@pytest.mark.slow
def test_lockstep_noise_off_reaches_formation_and_matches_fleet_sim(tmp_path, fig, duration_s, expect, tol):
    cfg = variant(tmp_path, fig, duration_s=duration_s, noise={"enabled": False}, criterion={"stop_on_pass": True})
    _out, summary, ref, err = run_beside_sim(tmp_path, cfg, "--quiet")
    assert summary["passed"] and expect in summary["shape"], summary["shape"]
    # stopped by the pass, judged on the hold that did
    assert summary["ticks_run"] < duration_s * 20 + 1 and summary["settling_time"] + 5.0 <= summary["ticks_run"] / 20.0
    if "ring" in fig:
        d = int(summary["shape"].split("{5/")[1][0])
        assert d in (2, 3)  # the star, in either ordering
    assert err < tol, err
    # the paper configs run under the safety filter: no contact, and each agent
    # filtered the very ticks fleet sim's batched filter did
    assert summary["contacts"]["count"] == 0 == ref.contacts["count"]
    active = sum(c.get("safety_active", 0) for c in summary["agent_counts"].values())
    if tol < 1e-6:
        assert active == ref.counts["safety_active"], (active, ref.counts)
    print(f"{fig}: largest distance from fleet sim over the run {err:.3g} m; filtered robot-ticks {active} "
          f"(fleet sim {ref.counts['safety_active']})")


@pytest.mark.slow
def test_a_dense_start_under_the_steering_filter_equals_fleet_sim_deadlocks_and_all(tmp_path):
    """Ten agent processes drawn into 2 x 2 m steer (v and omega) and resolve their
    deadlocks exactly as fleet sim's batched filter does, tick for tick."""
    data = yaml.safe_load((ROOT / "configs" / "safety" / "dense10.yaml").read_text())
    data.update(duration_s=40.0, seed=3, noise={"enabled": False}, criterion={"kind": "none"})
    cfg = tmp_path / "dense10.yaml"
    cfg.write_text(yaml.safe_dump(data))
    out, summary, ref, err = run_beside_sim(tmp_path, cfg)
    assert err < 1e-9, err
    assert summary["contacts"]["count"] == 0 == ref.contacts["count"]
    counts = summary["agent_counts"].values()
    assert sum(c["safety_active"] for c in counts) == ref.counts["safety_active"] > 0
    assert summary["deadlocks"]["episodes"] == ref.counts["deadlocks"]
    assert "deadlocks  " in out.stdout


@pytest.mark.slow
def test_lockstep_sensing_graph_matches_fleet_sim_and_the_views_carried_exactly_who_was_seen(tmp_path):
    """Fig. 8 with a 120-degree camera, range and occlusion: directed, switching neighbours. The
    tracker judges who sees whom on the true poses each tick, sends each robot only those, and
    the agents act on them: equal to fleet sim's same model to rounding, and the counts of
    switches, of robots alone and of neighbours seen agree with it exactly."""
    data = yaml.safe_load((ROOT / "configs" / "sensing" / "fig08_fov120.yaml").read_text())
    data.update(duration_s=30.0, noise={"enabled": False}, sensing={"fov_deg": 120, "range": 2.0, "occlusion": True},
                criterion={"kind": "none"})
    cfg = tmp_path / "fov.yaml"
    cfg.write_text(yaml.safe_dump(data))
    _out, summary, ref, err = run_beside_sim(tmp_path, cfg, "--quiet")
    assert err < 1e-9, err
    tc, agents = summary["tracker_counts"], summary["agent_counts"]
    assert ref.counts["sensing_switches"] > 5 and tc["sensing_switches"] == ref.counts["sensing_switches"]
    assert tc["sensing_alone"] == ref.counts["sensing_alone"] == sum(a["alone_ticks"] for a in agents.values())
    ticks = ref.counts["steps"] + 1
    assert sum(a["seen"] for a in agents.values()) == round(ref.counts["sensing_edges_mean"] * ticks)
    assert sum(a["tracks_created"] for a in agents.values()) > len(agents)  # neighbours came and went
    assert all(a["foreign_seen"] == 0 and a["partial_ticks"] == 0 for a in agents.values())


@pytest.mark.slow
def test_with_default_noise_the_circle_still_forms(tmp_path):
    # noise on: 2 cm, 5 deg, 5 % dropouts; the run stops once the strict criterion has held
    cfg = variant(tmp_path, "fig08_circle_complete.yaml", criterion={"stop_on_pass": True})
    out = fleet_run([str(cfg), "--out", str(tmp_path / "run"), "--quiet"], timeout=600)
    assert out.returncode == 0, out.stdout + out.stderr
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["passed"], summary
    assert summary["tracker_counts"]["cmd_missing"] == 0
    # stopped by the pass, before the 150 s the figure gives it, and judged on the hold that did
    assert summary["ticks_run"] < 3001 and summary["settling_time"] + 5.0 <= summary["ticks_run"] / 20.0, summary


@pytest.mark.slow
def test_parallel_vision_law_over_zenoh(tmp_path):
    cfg = variant(tmp_path, "fig12_parallel_vision.yaml", duration_s=30.0)
    out = fleet_run([str(cfg), "--out", str(tmp_path / "run"), "--quiet"], timeout=600)
    assert out.returncode == 0, out.stdout + out.stderr
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["passed"] and summary["shape"].startswith("parallel")


@pytest.mark.alone  # "the others go on": beside another test's load they too can miss the watchdog
@pytest.mark.slow
def test_killed_agent_is_stopped_by_watchdog_others_go_on_and_restart_rejoins(tmp_path):
    cfg = variant(tmp_path, "fig08_circle_complete.yaml", duration_s=40.0, noise={"enabled": False},
                  clock={"mode": "realtime", "time_scale": 2.0, "max_missed_frac": 1.0}, criterion={"kind": "none"})
    folder = tmp_path / "run"
    sup = subprocess.Popen([sys.executable, "-m", "fleet", "run", str(cfg), "--out", str(folder), "--external", "r3"],
                           cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    agent = None
    try:
        endpoint = None
        for line in sup.stdout:  # the supervisor prints the command for the external robot
            if line.strip().startswith("fleet agent"):
                parts = line.split()
                endpoint = parts[parts.index("--connect") + 1]
                run = parts[parts.index("--run") + 1]
                cred = Path(parts[parts.index("--credentials") + 1])  # a TLS bundle: --external is across hosts
                break
        assert endpoint and endpoint.startswith("tls/"), "supervisor printed no TLS agent command"

        def start_agent():
            return subprocess.Popen([sys.executable, "-m", "agents", "--run", run, "--id", "r3", "--credentials",
                                     str(cred), "--connect", endpoint], cwd=ROOT)

        agent = start_agent()
        creds = transport.load_identity(folder / "secrets" / "supervisor")
        with zenoh.open(transport.client_config([endpoint], creds)) as s:
            truth = Collector()
            s.declare_subscriber(keys.all_robots(run, "truth"), truth)

            def r3_state(items):
                rows = [json.loads(p) for k, p in items if k == keys.truth(run, "r3")]
                return rows[-1] if rows else None

            # moving under its own agent
            assert truth.wait(lambda it: (r := r3_state(it)) is not None and r["v"] > 0 and r["t"] > 3, 60)
            agent.send_signal(signal.SIGKILL)
            agent.wait()
            killed_at = r3_state(truth.items)["t"]
            # its robot stops by the tracker's watchdog (0.5 s of sim time), the others go on
            assert truth.wait(lambda it: r3_state(it)["v"] == 0.0, 20)
            stopped_at = r3_state(truth.items)["t"]
            assert stopped_at - killed_at < 1.5
            others = [json.loads(p) for k, p in truth.items[-20:] if k != keys.truth(run, "r3")]
            assert all(o["v"] > 0 for o in others)
            # a restarted agent rejoins: the robot moves again
            agent = start_agent()
            assert truth.wait(lambda it: r3_state(it)["v"] > 0 and r3_state(it)["t"] > stopped_at + 1, 60)
        code = sup.wait(timeout=120)
        summary = json.loads((folder / "summary.json").read_text())
        assert summary["tracker_counts"]["watchdog_stops"] >= 1
        # the outage is counted (this test of the watchdog lifts clock.max_missed_frac: a run
        # with it at its default fails, as it should, and how much is missed depends on the load)
        assert summary["missed_frac"] > 0, summary["missed_frac"]
        assert code == 0, code
    finally:
        for p in (agent, sup):
            if p is not None and p.poll() is None:
                p.kill()
                p.wait()
