import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from fleet.config import resolve
from fleet.config_io import config_metadata, experiment_from_metadata, load_experiment, parse_experiment
from fleet.errors import ConfigError
from tests.conftest import experiment

ROOT = Path(__file__).resolve().parents[2]
CONFIGS = sorted(p for p in (ROOT / "configs").rglob("*.yaml") if "sweeps" not in p.parts)  # sweeps: test_sweep_spec


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_shipped_config_validates(path):
    exp = load_experiment(path)
    assert resolve(exp).robots.poses is not None


def test_there_are_paper_configs():
    names = {p.name for p in CONFIGS}
    for fig in ("fig08", "fig10", "fig11", "fig12"):
        assert any(n.startswith(fig) for n in names)


def write(tmp_path, data) -> Path:
    p = tmp_path / "exp.yaml"
    p.write_text(yaml.safe_dump(data) if not isinstance(data, str) else data)
    return p


@pytest.mark.parametrize(
    "over,match",
    [
        ({"law": {"name": "circular-vision", "kappa": -0.1, "omega0": 0.2}}, r"law: kappa must have the sign of omega0 \(> 0 for omega0 = 0.2\)"),
        ({"law": {"name": "circular-vision", "kappa": 0.05, "omega0": -0.2}}, r"law: kappa must have the sign of omega0 \(< 0 for omega0 = -0.2\)"),
        ({"law": {"name": "parallel-vision", "kappa": 0.5}}, r"law: kappa must be < 0 for parallel-vision"),
        ({"law": {"name": "circular-vision", "kappa": 0.1, "omega0": 0.0}}, r"omega0 must be non-zero"),
        ({"law": {"name": "eq99", "kappa": 1}}, r"law\.name: 'eq99' is not one of"),
        ({"bogus": 1}, r"bogus: unknown key `bogus`"),
        ({"robots": {"count": 3, "colour": "red"}}, r"robots\.colour: unknown key `colour`"),
        ({"topology": {"edges": [["r1", "r2"], ["r3", "r4"]]}, "robots": {"count": 4}}, r"topology: the graph is not connected"),
        ({"topology": {"edges": [["r1", "r9"]]}}, r"unknown robot 'r9'"),
        ({"topology": "ring", "robots": {"count": 2}}, r"at least 3 robots"),
        ({"robots": {"count": 2, "ids": ["a", "b", "c"]}}, r"count 2 disagrees with 3 ids"),
        ({"robots": {"ids": ["a", "b b"]}}, r"must match"),
        ({"avoidance": {"enabled": True, "kappa_p": -1}}, r"avoidance\.kappa_p: Input should be greater than 0"),
        ({"duration_s": "long"}, r"duration_s: Input should be a valid number"),
        ({"robots": {"count": 5, "random": {"area": [0, 0.1, 0, 0.1], "min_separation": 1.0}}}, r"5 robots 1 m apart do not fit"),
    ],
)
def test_bad_configs_name_file_and_field(tmp_path, over, match):
    p = write(tmp_path, experiment(**over))
    with pytest.raises(ConfigError, match=match) as info:
        resolve(load_experiment(p))
    assert str(p) in str(info.value) or "robots.random" in str(info.value)


def test_yaml_syntax_error_and_missing_file(tmp_path):
    with pytest.raises(ConfigError, match=r"not valid YAML at line 2"):
        load_experiment(write(tmp_path, "name: x\n  bad: [\n"))
    with pytest.raises(ConfigError, match=r"cannot read"):
        load_experiment(tmp_path / "nope.yaml")
    with pytest.raises(ConfigError, match=r"expected a mapping"):
        load_experiment(write(tmp_path, "- 1\n- 2\n"))


def test_cli_bad_config_exits_2_with_one_line_and_no_traceback(tmp_path):
    p = write(tmp_path, experiment(law={"name": "circular-vision", "kappa": -1.0, "omega0": 0.2}))
    out = subprocess.run([sys.executable, "-m", "fleet", "sim", str(p)], capture_output=True, text=True)
    assert out.returncode == 2
    assert "Traceback" not in out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and str(p) in lines[0] and "law" in lines[0] and "kappa" in lines[0]


def test_a_clockwise_circle_takes_a_negative_kappa():
    exp = parse_experiment(experiment(law={"name": "circular-vision", "kappa": -0.05, "omega0": -0.2}))
    assert exp.law.kappa < 0 and exp.law.omega0 < 0


def test_resolution_is_seeded_and_respects_separation():
    exp = parse_experiment(experiment(seed=4))
    a, b = resolve(exp), resolve(exp)
    assert a.robots.poses == b.robots.poses
    other = resolve(parse_experiment(experiment(seed=5)))
    assert other.robots.poses != a.robots.poses
    import itertools, math
    for p, q in itertools.combinations(a.robots.poses, 2):
        assert math.hypot(p.x - q.x, p.y - q.y) >= 0.3


def test_metadata_round_trip():
    exp = parse_experiment(experiment(topology="ring"))
    meta = config_metadata(exp)
    assert set(meta) == {"json", "version"}
    back = experiment_from_metadata(meta)
    assert back == resolve(exp)


def test_explicit_ids_and_edges():
    exp = parse_experiment(experiment(robots={"ids": ["a", "b", "c"], "count": None},
                                      topology={"edges": [["a", "b"], ["b", "c"]]}))
    assert exp.graph().edges == ((0, 1), (1, 2))


def test_auto_transport_takes_views_where_neighbour_keys_cost_much_more():
    from fleet.config import VIEW_ABOVE_DEGREE

    def transport(n, topology, **over):
        return parse_experiment(experiment(robots={"count": n, "random": {"area": [-5, 5, -5, 5],
                                                                           "min_separation": 0.3}},
                                           topology=topology, **over)).transport()

    assert VIEW_ABOVE_DEGREE == 8
    assert transport(9, "complete") == "keys"  # 8 neighbours each: the contract's keys
    assert transport(10, "complete") == "view"  # 9 each: 10 x 10 deliveries a tick against 10
    assert transport(50, "ring") == "keys" and transport(50, "star") == "keys"  # sparse, however large
    assert transport(10, "complete", tracker={"transport": "keys"}) == "keys"  # asked for: kept
    assert transport(5, "ring", safety={"enabled": True}) == "view"
