"""Malformed sweep files: every one is exit 2, each line naming the sweep file and the field,
no traceback (issue: 9 of 15 malformed sweep files escaped)."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from fleet.cli.main import main
from tests.conftest import experiment

BASE = "base.yaml"


def sweep(**over) -> dict:
    doc = {"name": "s", "base": BASE, "axes": {"kappa": [0.05, 0.1]}}
    doc.update(over)
    return doc


# (id, sweep mapping or raw bytes, fragment of the error line)
CASES = [
    ("log-from-zero", sweep(axes={"kappa": {"from": 0, "to": 1, "num": 3, "log": True}}), "log spacing needs from and to > 0"),
    ("grid-too-large", sweep(axes={"seed": {"count": 100_000}, "kappa": [0.05, 0.1]}), "more than 100,000"),
    ("base-missing-absolute", sweep(base="/nonexistent/fleet/base.yaml"), "base: '/nonexistent/fleet/base.yaml' does not exist"),
    ("base-missing-relative", sweep(base="../../nope.yaml"), "base: '../../nope.yaml' does not exist"),
    ("base-directory", sweep(base="."), "base: '.' is not a regular file"),
    ("base-is-itself", sweep(base="sweep.yaml"), "is this sweep file itself"),
    ("base-is-a-sweep", sweep(base="other-sweep.yaml"), "is a sweep file"),
    ("base-invalid", sweep(base="bad-base.yaml"), "base: "),
    ("base-not-given", {"name": "s", "axes": {"kappa": [1]}}, "base: Field required"),
    ("set-bad-path", sweep(set={"law.kappa.x": 1}), "set law.kappa.x: kappa is not a mapping"),
    ("set-bad-value", sweep(set={"duration_s": "long"}), "set: duration_s"),
    ("axis-bad-path", sweep(axes={"law.kappa.x": [1]}), "axis law.kappa.x: kappa is not a mapping"),
    ("axis-empty", sweep(axes={"kappa": []}), "has no values"),
    ("num-string", sweep(axes={"kappa": {"from": 0.1, "to": 0.2, "num": "3"}}), "axes.kappa"),
    ("count-bool", sweep(axes={"seed": {"count": True}}), "axes.seed"),
    ("heatmap-unknown", sweep(heatmaps=[["kappa", "zzz"]]), "'zzz' is not an axis"),
    ("point-invalid", sweep(axes={"kappa": [-1.0]}), 'point {"kappa": -1.0}: law: kappa must have the sign'),
    ("top-level-list", b"- 1\n- 2\n", "expected a mapping"),
    # points that differ only in their seed are validated once: each seed is still checked
    ("seed-negative", sweep(axes={"kappa": [0.05], "seed": [0, -1]}), '"seed": -1}: seed: Input should be greater'),
    ("seed-bool", sweep(axes={"kappa": [0.05], "seed": [0, True]}), '"seed": true}: seed: Input should be a valid integer'),
]


@pytest.fixture
def folder(tmp_path) -> Path:
    (tmp_path / BASE).write_text(yaml.safe_dump(experiment()))
    (tmp_path / "bad-base.yaml").write_text(yaml.safe_dump(experiment(seed="7")))
    (tmp_path / "other-sweep.yaml").write_text(yaml.safe_dump(sweep()))
    return tmp_path


@pytest.mark.parametrize("name,doc,fragment", CASES, ids=[c[0] for c in CASES])
def test_malformed_sweep_is_exit_2_naming_file_and_field(folder, capsys, name, doc, fragment):
    path = folder / "sweep.yaml"
    path.write_bytes(doc if isinstance(doc, bytes) else yaml.safe_dump(doc).encode())
    code = main(["validate", str(path)])
    err = capsys.readouterr().err
    assert code == 2, err
    lines = err.strip().splitlines()
    assert lines and all(line.startswith(f"fleet: error: {path}") for line in lines), err
    assert fragment in err, err
    assert "Traceback" not in err


def test_at_least_fifteen_malformed_sweeps():
    assert len(CASES) >= 15


def test_points_that_differ_in_seed_get_their_own_seed_and_the_same_rest(folder):
    from fleet.sweep.spec import load_sweep

    path = folder / "sweep.yaml"
    path.write_text(yaml.safe_dump(sweep(axes={"kappa": [0.05, 0.1], "seed": {"count": 3}})))
    _spec, points = load_sweep(path)
    assert [(p.params["kappa"], p.params["seed"]) for p in points] == [(k, s) for k in (0.05, 0.1) for s in range(3)]
    for p in points:
        assert p.experiment["seed"] == p.params["seed"] and p.experiment["law"]["kappa"] == p.params["kappa"]
    assert len({p.id for p in points}) == 6
