"""The README's Python example runs as written, on a real recording."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

from fleet.analysis.recording import write_sim_result
from fleet.config_io import parse_experiment
from fleet.sim import simulate
from tests.conftest import experiment

ROOT = Path(__file__).resolve().parents[2]


def test_make_reader_example_defines_every_name_it_uses(tmp_path):
    blocks = re.findall(r"```python\n(.*?)```", (ROOT / "README.md").read_text(), re.S)
    example = next(b for b in blocks if "make_reader" in b)
    write_sim_result(simulate(parse_experiment(experiment(duration_s=1.0))), tmp_path / "run.mcap")
    out = subprocess.run([sys.executable, "-c", example], cwd=tmp_path, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert len(lines) == 11 and lines[0].startswith("{") and "'theta'" in lines[0]
