"""The README's first contact, as a new shell would run it: the quick start's
command from another folder with a relative config path, and `fleet` on the PATH the way the
README says."""

from __future__ import annotations

import json
import os
import subprocess

from tests.integration.conftest import ROOT, write_config, small_experiment


def new_shell(script: str, cwd) -> subprocess.CompletedProcess:
    """bash as a new login would start it: the PATH without the venv, no VIRTUAL_ENV."""
    env = {k: v for k, v in os.environ.items() if k not in ("VIRTUAL_ENV", "PYTHONPATH")}
    venv_bin = str(ROOT / ".venv" / "bin")
    env["PATH"] = os.pathsep.join(p for p in env.get("PATH", "").split(os.pathsep) if p != venv_bin)
    return subprocess.run(["bash", "-c", script], cwd=cwd, env=env, capture_output=True, text=True, timeout=300)


def test_fleet_is_on_the_path_as_the_readme_says(tmp_path):
    out = new_shell(f"source {ROOT}/.venv/bin/activate && fleet --version", tmp_path)
    assert out.returncode == 0 and out.stdout.startswith("fleet "), out.stdout + out.stderr
    out = new_shell(f"{ROOT}/.venv/bin/fleet --version", tmp_path)
    assert out.returncode == 0, out.stderr


def test_run_experiment_from_another_folder_takes_paths_from_there(tmp_path):
    (tmp_path / "mine").mkdir()
    # lockstep: this is about paths, and a 3 s realtime run beside other load can miss real time
    write_config(tmp_path / "mine", small_experiment("elsewhere", duration_s=3.0, criterion={"kind": "none"},
                                                     clock={"mode": "lockstep"}))
    cfg = next((tmp_path / "mine").glob("*.yaml"))
    out = new_shell(f"{ROOT}/run-experiment mine/{cfg.name} --out here-run", tmp_path)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "verdict    PASSED" in out.stdout
    summary = json.loads((tmp_path / "here-run" / "summary.json").read_text())
    assert summary["passed"] is True
    assert str(tmp_path / "here-run") in out.stdout  # the printed path is absolute: where it really is
