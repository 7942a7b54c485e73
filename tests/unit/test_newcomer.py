"""What a newcomer meets in their second hour: a mistyped command,
a value YAML read as text, the run folder, ./run-experiment with flags only."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def fleet(*args, cwd=ROOT):
    return subprocess.run([sys.executable, "-m", "fleet", *map(str, args)], capture_output=True, text=True, cwd=cwd)


def test_a_mistyped_command_gets_the_nearest():
    done = fleet("rnu", "x.yaml")
    assert done.returncode == 2 and "unknown command 'rnu'; did you mean 'run'?" in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1


def test_a_wrong_value_is_shown_as_written(tmp_path):
    cfg = tmp_path / "bad.yaml"
    cfg.write_text("name: x\nrobots: {count: 3, speed: fast}\nlaw: {name: circular-vision, kappa: 0.05, omega0: 0.2}\n")
    done = fleet("validate", cfg)
    assert done.returncode == 2 and "robots.speed: Input should be a valid number" in done.stderr
    assert "(got 'fast')" in done.stderr, done.stderr


def test_two_runs_in_one_second_get_folders_of_their_own(tmp_path):
    from fleet.config_io import parse_experiment
    from fleet.run.folders import claim_run_folder

    exp = parse_experiment({"name": "same", "robots": {"count": 2},
                            "law": {"name": "circular-vision", "kappa": 0.05, "omega0": 0.2}})
    got = [claim_run_folder(exp, tmp_path / "runs") for _ in range(3)]
    runs = [r for r, _ in got]
    assert len(set(runs)) == 3 and all(f.is_dir() and f.name == r for r, f in got)
    assert runs[1] == runs[0] + "-2" or runs[1].rsplit("-", 1)[0] != runs[0].rsplit("-", 1)[0]


def test_out_must_be_new_or_empty(tmp_path):
    from fleet.errors import StartupError
    from fleet.run.folders import check_run_folder

    folder = tmp_path / "busy"
    folder.mkdir()
    check_run_folder(folder)  # empty: fine
    (folder / "notes.txt").write_text("mine")
    with pytest.raises(StartupError, match=r"is not empty \(notes.txt\); give a new or empty folder"):
        check_run_folder(folder)


def test_run_experiment_takes_flags_without_a_config(tmp_path):
    """Flags first (./run-experiment --live) keep Fig. 8 as the config: the script's own logic,
    with `fleet` stubbed on PATH to print what it was given."""
    script = (ROOT / "run-experiment").read_text()
    body = script.split('source "$here/scripts/venv.sh"', 1)[1]
    stub = tmp_path / "fleet"
    stub.write_text('#!/usr/bin/env bash\necho "$@"\n')
    stub.chmod(0o755)
    test = tmp_path / "re.sh"
    test.write_text(f'set -euo pipefail\nhere="{ROOT}"\nexport PATH="{tmp_path}:$PATH"\n' + body)
    for args, want in ((["--live"], f"run {ROOT}/configs/paper/fig08_circle_complete.yaml --live"),
                       (["my.yaml", "--live"], "run my.yaml --live"),
                       ([], f"run {ROOT}/configs/paper/fig08_circle_complete.yaml")):
        done = subprocess.run(["bash", str(test), *args], capture_output=True, text=True)
        assert done.stdout.strip() == want, (args, done.stdout, done.stderr)


def test_the_potential_line_says_why_it_climbs():
    from fleet.analysis.summary import format_summary

    s = {"shape": "circle", "final": {"R": 0.0}, "min_distance_overall": 1.0, "min_neighbour_distance_overall": 1.0,
         "criterion": "none", "potential_monotone": False, "potential_max_rise": 5.06}
    assert "not monotone (largest climb 5.06); expected:" in format_summary(s)
