"""A custom law on the ROS 2 world, through fleet's pytest plugin (fleet_ros2): the agents run
the researcher's callable exactly as they run the paper's laws, against the ROS 2 test world
(in a frame other than 'world': the test world's mocap and truth take the config's frame)."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

from tests.ros2.helpers import ros2_experiment

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.slow
@pytest.mark.lasts(30)
def test_law_19_as_a_custom_law_drives_the_ros2_test_world(tmp_path, domain_id, fleet_ros2):
    shutil.copy(ROOT / "configs" / "custom" / "circle19.py", tmp_path / "circle19.py")
    data = ros2_experiment("custom-ros2", domain_id, duration_s=20.0,
                           clock={"mode": "realtime", "max_missed_frac": 0.1})
    data["law"] = {"name": "custom", "function": "circle19:omega", "params": {"kappa": 0.05, "omega0": 0.2}}
    data["safety"] = {**data.get("safety", {}), "orbit": 1.0}
    data["criterion"] = {"kind": "none"}
    data["world"]["ros2"]["frame_id"] = "map"  # a rehearsal in the lab's frame: the test world's truth is in it too
    cfg = tmp_path / "custom-ros2.yaml"
    cfg.write_text(yaml.safe_dump(data))
    out = fleet_ros2(cfg)
    assert out.exit_code == 0 and out.summary["verdict"] == "passed", out.console[-3000:]
    assert out.xy.shape[1:] == (5, 2) and out.t[-1] > 15.0
    # every robot drove its arc (the law's omega0 turns it) on the test world's own truth
    travelled = np.linalg.norm(np.diff(out.xy, axis=0), axis=-1).sum(axis=0)
    assert np.all(travelled > 0.2 * 10.0), travelled
    assert all(c["law_error"] == 0 and c["law_nonfinite"] == 0 for c in out.counts.values()), out.counts
    assert "custom circle19:omega" in out.console
