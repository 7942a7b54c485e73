"""The command line documents itself: every command in the top-level help, every argument and
option with a help text, the exit codes, --version."""

import argparse

import pytest

from fleet import __version__
from fleet.cli.main import build_parser, main


def subparsers(p: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    for a in p._actions:
        if isinstance(a, argparse._SubParsersAction):
            return dict(a.choices)
    return {}


def test_top_level_help_lists_every_command_and_the_exit_codes():
    p = build_parser()
    text = p.format_help()
    for name in subparsers(p):
        assert f"    {name}" in text, name
    assert {"run", "sim", "analyze", "recover", "reproduce", "router", "tracker", "agent", "validate"} <= set(subparsers(p))
    for code in ("0 ", "1 ", "2 ", "130"):
        assert f"  {code}" in text


def test_every_argument_and_option_has_help():
    missing = []
    for name, sp in subparsers(build_parser()).items():
        for a in sp._actions:
            if isinstance(a, argparse._HelpAction):
                continue
            if not a.help:
                missing.append(f"{name} {'/'.join(a.option_strings) or a.dest}")
    assert missing == []


def test_version(capsys):
    try:
        main(["--version"])
    except SystemExit as exc:
        assert exc.code == 0
    assert capsys.readouterr().out.strip() == f"fleet {__version__}"


def test_the_progress_line_fits_the_terminal_and_says_how_fast():
    import numpy as np

    from fleet.config_io import parse_experiment
    from fleet.run.progress import Progress
    from tests.conftest import experiment

    pr = Progress(parse_experiment(experiment(criterion={"kind": "circle"}, duration_s=60.0)), "x")
    assert pr.line(3, 1.0, 40).startswith("waiting for the first tick")
    pr.latest_t, pr.xy, pr.theta = 12.0, np.random.default_rng(0).random((5, 2)), np.zeros(5)
    for width in (40, 80, 200):
        assert len(pr.line(5, 3.0, width)) <= width
    full = pr.line(5, 3.0)
    assert "t=  12.0/60 s" in full and "x 4.0" in full and "ETA   12 s" in full and "not held" in full


def test_a_run_not_fully_observed_fails_saying_what_is_missing(tmp_path):
    from fleet.run import verdict

    assert verdict.failures("finished", 801, 801) == []
    assert verdict.failures("finished", 801, 700) == ["the recording misses 101 of the 801 ticks the tracker ran"]
    # which ones, when the supervisor knows: ranges, the first five
    assert verdict.failures("finished", 801, 700, missing=[(3, 3), (700, 799)]) == [
        "the recording misses 101 of the 801 ticks the tracker ran (ticks 3, 700-799)"]
    assert verdict.failures("finished", 20, 14, missing=[(k, k) for k in range(0, 12, 2)])[0].endswith(
        "(ticks 0, 2, 4, 6, 8, ...)")
    assert verdict.failures("router-died", 100, 100) == ["router died"]
    assert verdict.failures("finished", None, 50) == ["the tracker's tick count never arrived"]
    assert verdict.failures("interrupted", None, 50) == []
    assert verdict.failures("finished", 80, 80, {"lag_ms_max": 900}, 1.0) == []
    assert verdict.failures("finished", 80, 80, {"lag_ms_max": 2500}, 1.0) == [
        "not real time: the tracker fell 2.50 s behind the wall clock (clock.max_lag_s 1 s)"]
    assert verdict.failures("finished", 80, 80, {"lag_ms_max": 2500}, None) == []  # lockstep: no schedule
    # realtime: robots steered by stale commands on more than clock.max_missed_frac of their ticks
    tc = {"ticks": 201, "cmd_missing": 40}  # 5 robots x 200 steps: 4 %
    assert verdict.missed_frac(tc, 5) == 0.04
    assert verdict.failures("finished", 201, 201, tc, 1.0, (0.05, 5)) == []
    assert verdict.failures("finished", 201, 201, tc, 1.0, (0.02, 5)) == [
        "not real time: 40 of 1000 robot-ticks (4.0 %) were steered by a stale command, no answer to the tick "
        "before (clock.max_missed_frac 0.02)"]
    assert verdict.failures("finished", 201, 201, tc, None, None) == []  # lockstep: the tracker waits
    assert verdict.missed_frac({}, 5) is None and verdict.missed_frac({"ticks": 1}, 5) == 0.0
    log = tmp_path / "tracker.log"
    log.write_text('tracker: something\n{"ticks": 4801, "cmd_missing": 0}\n')
    assert verdict.tracker_ticks(log, {"ticks": 100}) == 4801  # its own exit line first
    assert verdict.tracker_ticks(None, {"ticks": 100}) == 100


@pytest.mark.slow
def test_sweep_with_an_unreachable_scheduler_or_a_bad_file_exits_2_with_one_line(tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    good = tmp_path / "s.yaml"
    good.write_text(f"name: s\nbase: {root / 'configs/paper/fig08_circle_complete.yaml'}\naxes: {{seed: [0]}}\n")
    bad = tmp_path / "b.yaml"
    bad.write_text(f"name: s\nbase: {root / 'configs/paper/fig08_circle_complete.yaml'}\naxes: {{kappa: [-1]}}\n")
    for args, needle in (([str(good), "--scheduler", "tcp://127.0.0.1:9"], "cannot reach the Dask scheduler"),
                         ([str(bad)], "kappa must have the sign of omega0")):
        out = subprocess.run([sys.executable, "-m", "fleet", "sweep", *args, "--out", str(tmp_path / "o")],
                             capture_output=True, text=True, timeout=120, cwd=root)
        assert out.returncode == 2, out.stdout + out.stderr
        err = out.stderr.strip().splitlines()
        assert len(err) == 1 and needle in err[0] and "Traceback" not in out.stderr, out.stderr


def test_set_overrides_a_field_by_dotted_path_and_names_a_bad_one(tmp_path, capsys):
    """--set on fleet sim (fleet run takes the same): the bare law of a paper config, as its
    point robots, gives the contacts the filter prevents; a misspelt path is one line, exit 2."""
    import json as _json

    cfg = "configs/paper/fig12_parallel_vision.yaml"
    bare = ["sim", cfg, "--json", "--duration", "10", "--set", "safety.enabled=false", "--set", "radius=0"]
    assert main(bare) == 2  # a short name is not a path: the error says which key is unknown
    assert "unknown key `radius`" in capsys.readouterr().err
    assert main(["sim", cfg, "--json", "--duration", "10", "--set", "safety.enabled=false",
                 "--set", "robots.radius=0"]) == 0
    out = _json.loads(capsys.readouterr().out)
    assert out["radius"] == 0.0 and out["contacts"]["count"] == 0 and "safety_active" not in out["counts"]
    assert main(["sim", cfg, "--set", "safety"]) == 2
    assert "give PATH=VALUE" in capsys.readouterr().err


def test_an_exponent_without_a_dot_is_a_number_as_in_json():
    """YAML 1.1 reads 1e-9 as a string; the resolved.json fleet run writes for its router has
    such numbers (pydantic's JSON), and so may a user's file."""
    from fleet.config_io import load_yaml

    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "e.yaml"
        p.write_text("a: 1e-9\nb: -2E+3\nc: 1.0e-09\nd: '1e-9'\ne: 12\n")
        assert load_yaml(p) == {"a": 1e-9, "b": -2000.0, "c": 1e-9, "d": "1e-9", "e": 12}
