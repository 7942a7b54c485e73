"""Bodies over real processes: a contact fails the run in every output, and the safety filter
prevents it (router, tracker, two agent processes, the recording read back)."""

import json

import pytest
import yaml

from fleet.cli.main import main
from tests.conftest import experiment
from tests.integration.conftest import fleet_run

HEAD_ON = experiment(
    name="head-on", duration_s=5.0, topology="complete",
    robots={"count": 2, "radius": 0.15, "random": None, "poses": [
        {"x": -0.5, "y": 0.0, "theta": 0.0}, {"x": 0.5, "y": 0.0, "theta": 3.141592653589793}]},
    law={"name": "circular-vision", "kappa": 1e-9, "omega0": 1e-9},  # straight at each other
    criterion={"kind": "none"}, noise={"enabled": False}, clock={"mode": "lockstep"})


def run(tmp_path, name, **over):
    cfg = tmp_path / f"{name}.yaml"
    doc = {**HEAD_ON, **over}
    cfg.write_text(yaml.safe_dump(doc))
    out = fleet_run([str(cfg), "--out", str(tmp_path / name)], timeout=180)
    summary = json.loads((tmp_path / name / "summary.json").read_text())
    return out, summary


def test_a_contact_fails_the_run_and_analyze_says_the_same(tmp_path, capsys):
    out, s = run(tmp_path, "bare")
    assert out.returncode == 1, out.stdout + out.stderr
    assert not s["passed"] and s["formation_passed"] and s["verdict"] == "failed"
    c = s["contacts"]
    assert c["count"] == 1 and c["pairs"][0][:2] == ["r1", "r2"] and c["stopped_robots"] == 2
    assert abs(c["first_t"] - 1.75) < 1e-3  # 0.7 m closed at 0.4 m/s, between two ticks
    assert any("contact(s) between bodies" in f for f in s["failures"])
    assert "FAILED     1 contact(s) between bodies" in out.stdout and "verdict    FAILED" in out.stdout
    assert "contacts   1 (r1-r2 at 1.75 s), 2 robots stopped by them" in out.stdout
    capsys.readouterr()
    assert main(["analyze", str(tmp_path / "bare" / "run.mcap"), "--json", "--no-plots"]) == 1
    again = json.loads(capsys.readouterr().out)
    assert again["contacts"] == c and again["passed"] is False


def test_an_allowed_contact_passes_and_is_still_reported(tmp_path):
    out, s = run(tmp_path, "allowed", criterion={"kind": "none", "allow_contact": True})
    assert out.returncode == 0, out.stdout + out.stderr
    assert s["passed"] and s["contacts"]["count"] == 1
    assert "(allowed: criterion.allow_contact)" in out.stdout


def test_the_safety_filter_stops_them_short_of_each_other(tmp_path):
    out, s = run(tmp_path, "safe", safety={"enabled": True})
    assert out.returncode == 0, out.stdout + out.stderr
    assert s["passed"] and s["contacts"]["count"] == 0
    assert s["min_distance_overall"] >= 0.38 - 1e-6  # 2 x 0.15 m bodies + 8 cm margin
    assert sum(c["safety_active"] for c in s["agent_counts"].values()) > 0
