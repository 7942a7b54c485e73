"""The README's experiment passes where the README shows it: in fleet run too.

`fleet sim` of it is tests/unit/test_readme.py; here the networked run, on the default tracker
noise it is written with, judged by the criterion that noise gives.
"""

from __future__ import annotations

import json
import math
import re

import pytest

from tests.integration.conftest import fleet_run


def _example() -> str:
    from tests.conftest import docs_text

    blocks = re.findall(r"```yaml\n(.*?)```", docs_text(), re.S)
    return next(b for b in blocks if b.startswith("name: my-circle"))


@pytest.mark.slow
def test_the_writing_an_experiment_example_passes_in_fleet_run_as_written(tmp_path):
    cfg = tmp_path / "my-circle.yaml"
    cfg.write_text(_example())
    out = fleet_run([str(cfg), "--out", str(tmp_path / "run")], timeout=600)
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-2000:]
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["verdict"] == "passed" and summary["contacts"]["count"] == 0
    tol = summary["tolerances"]
    # judged by the tracker it ran with: wider than the paper's 5 cm, and said so on the console
    assert tol["how"]["centre"] == "noise" and tol["centre"] > 0.05
    assert f"centre spread < {tol['centre'] * 100:.1f} cm" in out.stdout
    # and still a circle: the README's comment, and a fused error of the size the criterion assumed
    assert summary["settling_time"] < 300.0, summary["settling_time"]  # measured 109.75 s (lockstep: every run)
    measured = summary["tracking_error"]["rms_xy_m"]
    assert 0.5 < measured / tol["error_xy"] < 2.0, (measured, tol["error_xy"])
    assert math.isfinite(summary["final"]["centre_spread"]) and summary["final"]["centre_spread"] < tol["centre"]
