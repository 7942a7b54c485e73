"""Malformed experiment files: every one is exit 2 with one line per error, naming the file
and the field, and no traceback (issue: config and argument edge cases)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fleet.cli.main import main
from tests.conftest import experiment

ROOT = Path(__file__).resolve().parents[2]
GOOD = yaml.safe_dump(experiment())


def dump(**over) -> bytes:
    return yaml.safe_dump(experiment(**over)).encode()


# (id, file bytes, a fragment the single error line must contain)
CASES = [
    # syntax and encoding
    ("yaml-syntax", b"name: x\n  bad: [\n", "not valid YAML at line 2"),
    ("yaml-tab", b"name: x\n\tlaw: 1\n", "not valid YAML"),
    ("binary-junk", bytes(range(256)) * 4, "not UTF-8"),
    ("latin-1", "name: caf\xe9\n".encode("latin-1"), "not UTF-8"),
    ("nul-byte", GOOD.encode() + b"\x00", "binary data"),
    ("utf16-bom", GOOD.encode("utf-16"), "not UTF-8"),
    ("empty", b"", "expected a mapping"),
    ("list-top", b"- 1\n- 2\n", "expected a mapping"),
    ("scalar-top", b"42\n", "expected a mapping"),
    ("duplicate-key", GOOD.encode() + b"seed: 3\n", "duplicate key 'seed'"),
    ("duplicate-nested", b"name: x\nlaw: {name: circular-vision, kappa: 0.1, kappa: 0.2, omega0: 0.2}\n"
                         b"robots: {count: 3}\n", "duplicate key 'kappa'"),
    ("alias-bomb", b"a: &a [x, x, x, x, x, x, x, x, x]\nb: &b [*a, *a, *a, *a, *a, *a, *a, *a, *a]\n"
                   b"c: &c [*b, *b, *b, *b, *b, *b, *b, *b, *b]\nd: [*c, *c, *c, *c, *c, *c, *c, *c, *c]\n",
     "aliases"),
    ("too-large", b"# " + b"x" * (1 << 20) + b"\n" + GOOD.encode(), "larger than"),
    ("deep-nesting", b"[" * 5000 + b"]" * 5000, "YAML"),
    ("python-tag", b"name: !!python/object/apply:os.system ['true']\n", "not valid YAML"),
    # types
    ("duration-string", dump(duration_s="long"), "duration_s: Input should be a valid number"),
    ("count-float", dump(robots={"count": 2.5}), "robots.count"),
    ("count-list", dump(robots={"count": [1]}), "robots.count"),
    ("law-unknown", dump(law={"name": "eq99", "kappa": 1}), "law.name"),
    ("law-missing", dump(law=None), "law"),
    ("topology-unknown", dump(topology="hypercube"), "topology"),
    ("clock-mode", dump(clock={"mode": "warp"}), "clock.mode"),
    ("extra-top", dump(bogus=1), "bogus: unknown key `bogus`"),
    ("extra-nested", dump(noise={"camera": {"colour": 1}}), "noise.camera.colour"),
    # non-finite numbers
    ("duration-inf", GOOD.replace("duration_s: 10.0", "duration_s: .inf").encode(), "duration_s"),
    ("duration-nan", GOOD.replace("duration_s: 10.0", "duration_s: .nan").encode(), "duration_s"),
    ("speed-inf", dump(robots={"count": 5, "speed": float("inf")}), "robots.speed"),
    ("pose-rate-inf", dump(tracker={"pose_hz": float("inf")}), "tracker.pose_hz"),
    ("pose-nan", dump(robots={"count": 1, "poses": [{"x": float("nan"), "y": 0, "theta": 0}]}, topology="complete"),
     "robots.poses.0.x"),
    ("kappa-inf", dump(law={"name": "circular-vision", "kappa": float("inf"), "omega0": 0.2}), "law.kappa"),
    ("area-inf", dump(robots={"count": 3, "random": {"area": [0, float("inf"), 0, 1]}}), "robots.random.area"),
    # bounds that would hang or overflow a run
    ("duration-huge", dump(duration_s=1e308), "duration_s"),
    ("time-scale-tiny", dump(clock={"time_scale": 1e-9}), "clock.time_scale"),
    ("pose-rate-huge", dump(tracker={"pose_hz": 1e9}), "tracker.pose_hz"),
    ("ticks-too-many", dump(duration_s=900000.0, tracker={"pose_hz": 1000.0}), "steps"),
    ("count-too-many", dump(robots={"count": 501}), "robots.count"),
    ("count-does-not-fit", dump(robots={"count": 500}), "do not fit"),
    ("substeps-huge", dump(tracker={"physics_substeps": 10**9}), "tracker.physics_substeps"),
    # ids and names
    ("id-newline", dump(robots={"ids": ["r1\n", "r2", "r3"], "count": None}), "must match"),
    ("id-dash", dump(robots={"ids": ["-x", "r2", "r3"], "count": None}), "must match"),
    ("id-wildcard", dump(robots={"ids": ["*", "r2", "r3"], "count": None}), "must match"),
    ("id-slash", dump(robots={"ids": ["a/b", "r2", "r3"], "count": None}), "must match"),
    ("id-duplicate", dump(robots={"ids": ["a", "a", "b"], "count": None}), "unique"),
    ("name-dash", dump(name="-evil"), "name"),
    ("name-newline", dump(name="x\n"), "name"),
    ("name-wildcard", dump(name="a*"), "name"),
    # paper rules
    ("kappa-sign", dump(law={"name": "circular-vision", "kappa": 0.05, "omega0": -0.2}), "sign of omega0"),
    ("parallel-kappa", dump(law={"name": "parallel-vision", "kappa": 0.5}), "kappa must be < 0"),
    ("graph-disconnected", dump(topology={"edges": [["r1", "r2"], ["r3", "r4"]]}, robots={"count": 4}),
     "not connected"),
]


def raw(text: str) -> bytes:
    """A file from hand-written YAML below the good file's required keys."""
    return ("name: t\nrobots: {count: 5}\nlaw: {name: circular-vision, kappa: 0.05, omega0: 0.2}\n" + text).encode()


# no type coercion (a string is not a number, a bool not a count, "no" not a bool),
# bounds that overflowed, placements that cannot be drawn, YAML types that are not config values
CASES += [
    ("sigma-string", dump(noise={"camera": {"sigma_xy": "0.02"}}), "noise.camera.sigma_xy: Input should be a valid number"),
    ("count-true", dump(robots={"count": True}), "robots.count: Input should be a valid integer"),
    ("enabled-no", dump(avoidance={"enabled": "no"}), "avoidance.enabled: Input should be a valid boolean"),
    ("seed-string", dump(seed="7"), "seed: Input should be a valid integer"),
    ("duration-bool", dump(duration_s=True), "duration_s: Input should be a valid number"),
    ("kappa-string", dump(law={"name": "circular-vision", "kappa": "0.05", "omega0": 0.2}), "law.kappa"),
    ("speed-bool", dump(robots={"count": 5, "speed": True}), "robots.speed"),
    ("stop-on-pass-yes-string", dump(criterion={"stop_on_pass": "yes"}), "criterion.stop_on_pass"),
    ("substeps-string", dump(tracker={"physics_substeps": "5"}), "tracker.physics_substeps"),
    ("pose-hz-string", dump(tracker={"pose_hz": "20"}), "tracker.pose_hz"),
    ("time-scale-string", dump(clock={"time_scale": "2"}), "clock.time_scale"),
    ("mode-int", dump(clock={"mode": 1}), "clock.mode"),
    ("min-separation-string", dump(robots={"count": 5, "random": {"min_separation": "0.3"}}),
     "robots.random.min_separation"),
    ("dropout-bool", dump(noise={"camera": {"dropout": False}}), "noise.camera.dropout"),
    ("noise-enabled-string", dump(noise={"enabled": "false"}), "noise.enabled"),
    ("occlusion-string", dump(sensing={"occlusion": "true"}), "sensing.occlusion"),
    ("hold-bool", dump(criterion={"hold_s": True}), "criterion.hold_s"),
    ("plots-at-string", dump(plots={"at": ["a"]}), "plots.at.0"),
    ("ids-int", dump(robots={"ids": [1, "r2", "r3"], "count": None}), "robots.ids.0"),
    ("law-name-int", dump(law={"name": 19, "kappa": 0.05, "omega0": 0.2}), "law.name"),
    ("topology-int", dump(topology=5), "topology"),
    ("area-1e308", dump(robots={"count": 3, "random": {"area": [-1e308, 1, -1, 1]}}), "robots.random.area.0"),
    ("heading-1e308", dump(robots={"count": 3, "random": {"heading": [0, 1e308]}}), "robots.random.heading.1"),
    ("pose-x-1e308", dump(robots={"count": 1, "poses": [{"x": 1e308, "y": 0, "theta": 0}]}), "robots.poses.0.x"),
    ("pose-theta-1e308", dump(robots={"count": 1, "poses": [{"x": 0, "y": 0, "theta": -1e308}]}),
     "robots.poses.0.theta"),
    ("placement-jams", dump(robots={"count": 80, "random": {"area": [-1.5, 1.5, -1.5, 1.5], "min_separation": 0.3}}),
     "cannot place 80 robots"),
    ("edge-duplicate", dump(topology={"edges": [["r1", "r2"], ["r2", "r1"], ["r2", "r3"], ["r3", "r4"],
                                                ["r4", "r5"]]}), "listed twice"),
    ("edge-not-a-pair", dump(topology={"edges": [["r1"]]}), "topology.edges.0"),
    ("yaml-date", raw("description: 2020-01-01\n"), "is not a config value; quote it"),
    ("yaml-binary", raw("description: !!binary aGVsbG8=\n"), "is not a config value"),
    ("yaml-set", raw("description: !!set {a, b}\n"), "is not a config value"),
    ("yaml-int-key", raw("1: x\n"), "1: unknown key `1`"),
    # in the author's words: the key or value they wrote, and the nearest one that exists
    ("typo-key", dump(avoidance={"kapa_p": 0.1}), "avoidance.kapa_p: unknown key `kapa_p` (did you mean `kappa_p`?)"),
    ("typo-topology", dump(topology="rign"), "topology: 'rign' is not one of complete, ring, path, star, cycle, edges "
                                            "(did you mean 'ring'?)"),
    ("typo-law", dump(law={"name": "circular-vison", "kappa": 0.05, "omega0": 0.2}), "(did you mean 'circular-vision'?)"),
]


@pytest.mark.parametrize("name,data,fragment", CASES, ids=[c[0] for c in CASES])
def test_malformed_file_is_exit_2_and_one_line(tmp_path, capsys, name, data, fragment):
    path = tmp_path / f"{name}.yaml"
    path.write_bytes(data)
    code = main(["validate", str(path)])
    err = capsys.readouterr().err
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert str(path) in lines[0] and fragment in lines[0], lines[0]


def test_at_least_seventy_malformed_files():
    assert len(CASES) >= 70  # 40 malformed values and fields, 30 coercions, bounds and YAML types


def test_a_fifo_given_as_config_is_refused_at_once(tmp_path, capsys):
    import os

    fifo = tmp_path / "pipe.yaml"
    os.mkfifo(fifo)  # nobody writes to it: opening it for reading would block forever
    assert main(["validate", str(fifo)]) == 2
    err = capsys.readouterr().err
    assert f"{fifo}: not a regular file" in err


def test_validate_checks_every_file_before_it_fails(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_bytes(dump(seed="7"))
    good = tmp_path / "good.yaml"
    good.write_text(GOOD)
    assert main(["validate", str(bad), str(good), str(bad)]) == 2
    out = capsys.readouterr()
    assert f"{good}: ok" in out.out and out.err.count(str(bad)) == 2


def test_several_errors_are_listed_one_a_line(tmp_path, capsys):
    path = tmp_path / "many.yaml"
    path.write_bytes(dump(duration_s="long", seed=-1, bogus=2))
    assert main(["validate", str(path)]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 3 and all(str(path) in line for line in lines)
    for field in ("duration_s", "seed", "bogus"):
        assert sum(f"{path}: {field}: " in line for line in lines) == 1, lines


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(junk=st.binary(max_size=300) | st.text(max_size=300).map(str.encode))
def test_any_bytes_are_a_clean_error_or_a_valid_experiment(tmp_path, capsys, junk):
    path = tmp_path / "fuzz.yaml"
    path.write_bytes(junk)
    code = main(["validate", str(path)])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") >= 1 and "Traceback" not in err
    assert all(line.startswith(f"fleet: error: {path}") for line in err.strip().splitlines())


def run_cli(*args, cwd=ROOT) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "fleet", *args], capture_output=True, text=True, cwd=cwd,
                          timeout=60)


def test_fleet_run_refuses_bad_files_before_starting_anything(tmp_path):
    for name, data, fragment in [c for c in CASES if c[0] in ("binary-junk", "duration-inf", "id-newline")]:
        path = tmp_path / f"{name}.yaml"
        path.write_bytes(data)
        out = run_cli("run", str(path), "--out", str(tmp_path / f"run-{name}"))
        assert out.returncode == 2 and "Traceback" not in out.stderr, out.stderr
        assert len(out.stderr.strip().splitlines()) == 1 and fragment in out.stderr
        assert not (tmp_path / f"run-{name}").exists()


def test_bad_arguments_are_exit_2_one_line(tmp_path):
    good = tmp_path / "good.yaml"
    good.write_text(GOOD)
    for args, fragment in [
        (["run", str(good), "--duration", "1e308", "--out", str(tmp_path / "r1")], "duration_s"),
        (["run", str(good), "--duration", "inf", "--out", str(tmp_path / "r2")], "duration_s"),
        (["router", str(good), "--run", "a*", "--secrets", str(tmp_path / "s")], "run id"),
        (["tracker", "--run", "fleet/**", "--connect", "tcp/127.0.0.1:9"], "run id"),
        (["agent", "--run", "x", "--id", "r1\n", "--connect", "tcp/127.0.0.1:9"], "robot id"),
    ]:
        out = run_cli(*args)
        assert out.returncode == 2, (args, out.stderr)
        assert "Traceback" not in out.stderr and len(out.stderr.strip().splitlines()) == 1, out.stderr
        assert fragment in out.stderr, out.stderr
    assert not (tmp_path / "r1").exists() and not (tmp_path / "s").exists()


@pytest.mark.parametrize("law", ["parallel-heading", "parallel-normalized", "circular-heading"])
def test_fleet_run_refuses_the_heading_laws_naming_the_law(tmp_path, law):
    kappa = -0.5 if law.startswith("parallel") else 0.05
    path = tmp_path / "h.yaml"
    path.write_bytes(dump(law={"name": law, "kappa": kappa, "omega0": 0.2 if law.startswith("circ") else 0.0}))
    out = run_cli("run", str(path), "--out", str(tmp_path / "run"))
    assert out.returncode == 2 and "Traceback" not in out.stderr
    line = out.stderr.strip()
    assert "\n" not in line and law in line and "fleet sim only" in line and "law.name" in line
    assert not (tmp_path / "run").exists()
    assert run_cli("sim", str(path), "--duration", "2").returncode in (0, 1)  # fleet sim still runs it
