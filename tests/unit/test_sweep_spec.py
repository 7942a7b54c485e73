"""Sweep files: axes, grid points, ids for resume, and clear errors (pure)."""

import pytest

from fleet.errors import ConfigError
from fleet.sweep.spec import load_sweep
from fleet.sweep.table import Journal

ROOT_BASE = "{root}/configs/paper/fig08_circle_complete.yaml"


def write(tmp_path, text, name="s.yaml"):
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    p = tmp_path / name
    p.write_text(text.replace("{base}", ROOT_BASE.format(root=root)))
    return p


def test_the_grid_is_the_product_of_the_axes_each_point_a_valid_experiment(tmp_path):
    spec, points = load_sweep(write(tmp_path, """
name: g
base: {base}
set: {duration_s: 5, sensing.range: 2.0}
axes:
  kappa: [0.05, 0.1]
  n: {from: 3, to: 7, num: 3}
  fov: [120, 360]
  seed: {count: 2, from: 7}
heatmaps: [[kappa, n]]
"""))
    assert len(points) == 2 * 3 * 2 * 2
    assert spec.values()["n"] == [3, 5, 7] and spec.values()["seed"] == [7, 8]
    p = points[-1]
    assert p.params == {"kappa": 0.1, "n": 7, "fov": 360, "seed": 8}
    e = p.experiment
    assert e["law"]["kappa"] == 0.1 and e["robots"]["count"] == 7 and e["robots"]["ids"] is None
    assert e["sensing"] == {**e["sensing"], "fov_deg": 360.0, "range": 2.0} and e["duration_s"] == 5
    assert len({q.id for q in points}) == len(points)
    _, again = load_sweep(write(tmp_path, open(tmp_path / "s.yaml").read(), "t.yaml"))
    assert [q.id for q in again] == [q.id for q in points]  # stable ids: what a rerun skips


@pytest.mark.parametrize("text,message", [
    ("axes: {kappa: [0.05, -0.1]}", r"point \{\"kappa\": -0.1\}.*law: kappa must have the sign of omega0"),
    ("axes: {kapa: [0.05]}", r"kapa: unknown key `kapa`"),
    ("axes: {kappa: [0.1]}\nheatmaps: [[kappa, n]]", r"heatmaps: 'n' is not an axis"),
    ("axes: {kappa: []}", r"axis 'kappa' has no values"),
    ("axes: {kappa: [0.1], law.kappa: [0.2]}", r"two axes name the same field"),
    ("axes: {graph: [ring], n: [2]}", r"topology: a ring needs at least 3 robots"),
])
def test_a_bad_sweep_names_the_file_the_point_and_the_field(tmp_path, text, message):
    path = write(tmp_path, f"name: bad\nbase: {{base}}\n{text}\n")
    with pytest.raises(ConfigError, match=message) as info:
        load_sweep(path)
    assert str(path) in str(info.value)


def test_the_journal_keeps_the_newest_row_and_skips_a_line_cut_short(tmp_path):
    j = Journal(tmp_path)
    j.append([{"id": "a", "passed": False}, {"id": "b", "passed": True}])
    j.append([{"id": "a", "passed": True}])
    with open(j.path, "a") as f:
        f.write('{"id": "c", "pass')  # killed mid-write
    assert j.read() == {"a": {"id": "a", "passed": True}, "b": {"id": "b", "passed": True}}


def test_every_shipped_sweep_loads_with_every_point_valid():
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    files = sorted((root / "configs" / "sweeps").glob("*.yaml"))
    assert len(files) >= 5
    for f in files:
        spec, points = load_sweep(f)
        assert points and spec.heatmaps, f


def test_heatmap_numbers_read_on_their_own_cell():
    """A settling map (magma_r: long times are nearly black) writes its numbers in white there."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from fleet.sweep.maps import _ink

    fig, ax = plt.subplots()
    im = ax.imshow(np.array([[10.0, 200.0]]), cmap="magma_r")
    assert _ink(im, 200.0) == "w" and _ink(im, 10.0) == "k" and _ink(im, float("nan")) == "k"
    plt.close(fig)
