"""The README's and the guides' examples run as written (the Python one on a real recording)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from fleet.analysis.recording import write_sim_result
from fleet.config_io import parse_experiment
from fleet.sim import simulate
from tests.conftest import docs_text, experiment

ROOT = Path(__file__).resolve().parents[2]


def test_make_reader_example_defines_every_name_it_uses(tmp_path):
    blocks = re.findall(r"```python\n(.*?)```", docs_text(), re.S)
    example = next(b for b in blocks if "make_reader" in b)
    write_sim_result(simulate(parse_experiment(experiment(duration_s=1.0))), tmp_path / "run.mcap")
    out = subprocess.run([sys.executable, "-c", example], cwd=tmp_path, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert len(lines) == 11 and lines[0].startswith("{") and "'theta'" in lines[0]


def _yaml_blocks() -> list[str]:
    return re.findall(r"```yaml\n(.*?)```", docs_text(), re.S)


@pytest.mark.slow
def test_the_writing_an_experiment_example_validates_and_passes_as_written(tmp_path):
    """Every snippet runs as shown (a 7-robot ring once needed ~520 s where the text said 120);
    fleet sim here, fleet run in tests/integration/test_readme_run.py."""
    import yaml

    from fleet.analysis.summary import evaluate

    text = next(b for b in _yaml_blocks() if b.startswith("name: my-circle"))
    path = tmp_path / "my.yaml"
    path.write_text(text)
    from fleet.config_io import load_experiment

    exp = load_experiment(path)
    result = simulate(exp)
    summary = evaluate(result.exp, result.t, result.xy, result.theta, result.contacts, result.v)
    assert summary["passed"], (summary["settling_time"], exp.duration_s, summary["contacts"])
    assert yaml.safe_load(text)["duration_s"] == exp.duration_s


def test_the_sensing_and_sweep_snippets_validate(tmp_path):
    import shutil

    import yaml

    from fleet.cli.main import main

    blocks = _yaml_blocks()
    sensing = next(b for b in blocks if b.startswith("sensing:"))
    (tmp_path / "sensing.yaml").write_text(yaml.safe_dump({**experiment(), **yaml.safe_load(sensing)}))
    sweep = next(b for b in blocks if "axes:" in b)
    (tmp_path / "paper").mkdir()
    shutil.copy(ROOT / "configs" / "paper" / "fig08_circle_complete.yaml", tmp_path / "paper")
    (tmp_path / "sweeps").mkdir()
    (tmp_path / "sweeps" / "s.yaml").write_text(sweep)
    safety = next(b for b in blocks if b.startswith("safety:"))  # with an arena the robots fit in
    (tmp_path / "safety.yaml").write_text(yaml.safe_dump({**experiment(), **yaml.safe_load(safety)}))
    assert main(["validate", str(tmp_path / "sensing.yaml"), str(tmp_path / "sweeps" / "s.yaml"),
                 str(tmp_path / "safety.yaml")]) == 0
