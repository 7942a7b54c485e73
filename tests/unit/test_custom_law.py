"""Custom control laws (fleet.control.custom): found, checked, called, and refused in one line.

The networked proofs (byte-identical truth in a lockstep run, a law that raises mid-run, the
sweep on Dask, `fleet new law`) are in tests/integration/test_custom_law.py."""

from __future__ import annotations

import math
import textwrap
from pathlib import Path

import numpy as np
import pytest
import yaml

from agents.policy import decide, decide_custom
from fleet.cli.main import main
from fleet.config_io import load_experiment
from fleet.control import custom
from fleet.control.graph import make_graph
from fleet.sim import simulate, simulate_batch
from fleet.wire import acl
from fleet.wire.messages import agent_config_for

ROOT = Path(__file__).resolve().parents[2]
CUSTOM = ROOT / "configs" / "custom"
FIG08 = ROOT / "configs" / "paper" / "fig08_circle_complete.yaml"

PURSUIT = """
import numpy as np

def omega(m, k):
    return k * np.sum(np.where(m.weights != 0, m.weights * m.bearing, 0.0), axis=-1)
"""


def experiment(folder: Path, law_src: str | None = PURSUIT, module: str = "mylaw", **over) -> Path:
    """A small pursuit experiment in folder, with its law module beside it."""
    if law_src is not None:
        (folder / f"{module}.py").write_text(textwrap.dedent(law_src))
    doc = {"name": "t", "duration_s": 5.0, "robots": {"count": 4, "radius": 0.0,
                                                     "random": {"area": [-1, 1, -1, 1], "min_separation": 0.3}},
           "topology": "cycle", "law": {"name": "custom", "function": f"{module}:omega", "params": {"k": 0.3}},
           "criterion": {"kind": "circle", "radius": "any", "allow_contact": True}}
    for key, value in over.items():
        if isinstance(value, dict) and isinstance(doc.get(key), dict):
            doc[key] = {**doc[key], **value}
        else:
            doc[key] = value
    path = folder / "exp.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


BAD = [  # (case, law source or None (no module), overrides, the field named, a fragment of the line)
    ("module not found", None, {}, "law.function", "module 'mylaw' not found"),
    ("no such callable", PURSUIT, {"law": {"function": "mylaw:omga"}}, "law.function", "did you mean 'omega'"),
    ("not a callable", "omega = 3\n", {}, "law.function", "is a int, not a callable"),
    ("bad function syntax", PURSUIT, {"law": {"function": "mylaw.omega"}}, "law.function", "should match pattern"),
    ("param not taken", PURSUIT, {"law": {"params": {"k": 0.3, "gain": 1.0}}}, "law.params.gain",
     "takes no parameter 'gain'"),
    ("param misspelt", PURSUIT, {"law": {"params": {"kk": 0.3}}}, "law.params.kk", "did you mean 'k'"),
    ("param missing", PURSUIT, {"law": {"params": {}}}, "law.params", "needs 'k'"),
    ("param of the wrong type", PURSUIT, {"law": {"params": {"k": {"a": 1}}}}, "law.params.k", "got dict"),
    ("no measurements argument", "def omega(*, k):\n    return 0.0\n", {}, "law.function",
     "must take the measurements as its first argument"),
    ("raises on import", "import numpy as np\nraise RuntimeError('lab hardware missing')\n", {}, "law.function",
     "raised RuntimeError: lab hardware missing"),
    ("syntax error", "def omega(m, k):\n    return k *\n", {}, "law.function", "raised SyntaxError"),
    ("raises on the probe", "def omega(m, k):\n    return m.bearing[7]\n", {}, "law.function",
     "raised IndexError"),
    ("wrong shape", "def omega(m, k):\n    return k * m.bearing\n", {}, "law.function",
     "returned omega of shape (4, 4), expected shape (4,)"),
    ("wrong shape for one robot",
     "import numpy as np\ndef omega(m, k):\n    return np.atleast_1d(k * np.where(m.weights != 0, m.bearing, 0).sum(axis=-1))\n",
     {}, "law.function", "expected a number (one per robot) for robot r1"),
    ("not finite", "import numpy as np\ndef omega(m, k):\n    return np.log(m.range.sum(axis=-1) - 1e9)\n", {},
     "law.function", "returned omega not finite (nan at index 0)"),
    ("a tuple of three", "def omega(m, k):\n    return 0.1, 0.2, 0.3\n", {}, "law.function", "tuple of 3"),
    ("a string", "def omega(m, k):\n    return 'left'\n", {}, "law.function", "not a number"),
    ("kappa with a custom law", PURSUIT, {"law": {"kappa": 0.1}}, "law", "takes its own in law.params"),
    ("function with a built-in law", PURSUIT, {"law": {"name": "circular-vision", "kappa": 0.05, "omega0": 0.2}},
     "law", "law.function is for name: custom"),
    ("no function", PURSUIT, {"law": {"name": "custom", "function": None}}, "law", "needs law.function"),
    ("circle without radius", PURSUIT, {"criterion": {"kind": "circle", "radius": None}}, "criterion.radius",
     "has no omega0 to give the circle's radius"),
    ("sha256 pinned, file changed", PURSUIT, {"law": {"sha256": "0" * 64}}, "law.sha256", "not the 0000"),
    ("file not there", PURSUIT, {"law": {"file": "elsewhere.py"}}, "law.file", "is not a file"),
]


@pytest.mark.parametrize("case,src,over,field,fragment", BAD, ids=[b[0] for b in BAD])
def test_bad_law_is_one_line_naming_file_and_field_and_exit_2(tmp_path, capsys, case, src, over, field, fragment):
    path = experiment(tmp_path, src, **over)
    code = main(["sim", str(path)])
    err = capsys.readouterr().err
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert str(path) in lines[0] and f" {field}" in lines[0] and fragment in lines[0], lines[0]
    assert "Traceback" not in err


def test_a_law_found_beside_the_experiment_is_pinned_by_its_sha256(tmp_path):
    exp = load_experiment(experiment(tmp_path))
    assert exp.law.file == str((tmp_path / "mylaw.py").resolve())
    assert exp.law.sha256 == custom.sha256_of(tmp_path / "mylaw.py")
    # the module on sys.path too (a lab's installed package)
    import sys

    lib = tmp_path / "lib"
    lib.mkdir()
    (lib / "labpkg").mkdir()
    (lib / "labpkg" / "__init__.py").write_text("")
    (lib / "labpkg" / "laws.py").write_text(textwrap.dedent(PURSUIT))
    sys.path.insert(0, str(lib))
    try:
        other = tmp_path / "other"
        other.mkdir()
        exp = load_experiment(experiment(other, None, law={"function": "labpkg.laws:omega"}))
        assert exp.law.file == str((lib / "labpkg" / "laws.py").resolve())
        assert simulate(exp).xy.shape[1] == 4
    finally:
        sys.path.remove(str(lib))


def test_an_edited_law_is_refused_where_it_is_imported(tmp_path):
    exp = load_experiment(experiment(tmp_path))
    (tmp_path / "mylaw.py").write_text(textwrap.dedent(PURSUIT) + "\n# edited\n")
    custom._loaded.clear()
    with pytest.raises(Exception, match="not the file the experiment recorded"):
        custom.load(exp.law)


def test_the_measurements_hold_no_heading_and_no_position():
    # the contract: what a camera gives (docs/laws.md); a heading or a position would break it
    assert custom.Measurements._fields == ("bearing", "range", "flow", "loom", "weights", "speed", "omega_self", "t")


@pytest.mark.slow
def test_law_19_as_a_custom_law_is_bit_for_bit_the_built_in_in_fleet_sim():
    built_in = load_experiment(FIG08)
    own = load_experiment(CUSTOM / "fig08_custom19.yaml")
    for safety, avoid in ((True, False), (False, False), (False, True)):
        upd = lambda e: e.model_copy(update={"safety": e.safety.model_copy(update={"enabled": safety}),  # noqa: E731
                                             "avoidance": e.avoidance.model_copy(update={"enabled": avoid})})
        a, b = simulate(upd(built_in)), simulate(upd(own))
        assert a.xy.tobytes() == b.xy.tobytes() and a.theta.tobytes() == b.theta.tobytes(), (safety, avoid)
        assert a.omega.tobytes() == b.omega.tobytes()


def test_a_batch_of_custom_law_runs_equals_each_run_alone():
    base = load_experiment(CUSTOM / "pursuit.yaml").model_copy(update={"duration_s": 20.0})
    exps = [base.model_copy(update={"seed": s}) for s in (1, 2, 3)]
    batch = simulate_batch(exps)
    for e, b in zip(exps, batch):
        alone = simulate(e)
        assert alone.xy.tobytes() == b.xy.tobytes()


def test_params_that_differ_are_not_batched_together():
    from fleet.sim import batch_shape

    base = load_experiment(CUSTOM / "pursuit.yaml")
    other = base.model_copy(update={"law": base.law.model_copy(update={"params": {"k": 0.4}})})
    assert batch_shape(base) != batch_shape(other)
    with pytest.raises(ValueError, match="function, file and params"):
        simulate_batch([base, other])


class _M:
    """One robot's measurements, as its agent builds them."""

    @staticmethod
    def of(bearings, ranges=None, flows=None, looms=None):
        k = len(bearings)
        meas = [(f"r{j}", (ranges or [1.0] * k)[j], bearings[j], (flows or [math.nan] * k)[j],
                 (looms or [math.nan] * k)[j]) for j in range(k)]
        return meas


def _cfg(tmp_path, src=PURSUIT, **over):
    exp = load_experiment(experiment(tmp_path, src, **over))
    from fleet.config import resolve

    return agent_config_for(resolve(exp), "run", "r1"), custom.load(exp.law)


def test_pursuit_turns_towards_the_robot_it_pursues(tmp_path):
    # sign convention: a bearing to the left (counter-clockwise, > 0) turns the robot left (omega > 0)
    cfg, fn = _cfg(tmp_path)
    left = decide_custom(cfg, fn, _M.of([0.5]), 0.0, 1.0)
    right = decide_custom(cfg, fn, _M.of([-0.5]), 0.0, 1.0)
    assert left.omega == pytest.approx(0.15) and right.omega == pytest.approx(-0.15)
    assert left.v == cfg.speed and not left.safe


def test_what_a_custom_law_returns_is_saturated_and_a_fault_is_a_safe_stop(tmp_path):
    cfg, fn = _cfg(tmp_path, "def omega(m, k):\n    return 1e3 * k, 50.0\n")
    d = decide_custom(cfg, fn, _M.of([0.1]), 0.0, 1.0)
    assert (d.v, d.omega) == (cfg.speed, cfg.omega_max)  # v <= speed, |omega| <= omega_max
    for src, fault in (("def omega(m, k):\n    raise ZeroDivisionError('x')\n", "law_error"),
                       ("def omega(m, k):\n    return float('nan')\n", "law_nonfinite"),
                       ("def omega(m, k):\n    return float('inf'), 0.1\n", "law_nonfinite"),
                       ("def omega(m, k):\n    return [0.1, 0.2]\n", "law_error")):
        fn = _compiled(tmp_path, src)
        d = decide_custom(cfg, fn, _M.of([0.1]), 0.0, 1.0)
        assert d.safe and (d.v, d.omega) == (0.0, 0.0) and d.fault == fault, src


def _compiled(tmp_path, src):
    ns: dict = {}
    exec(compile(src, str(tmp_path / "inline.py"), "exec"), ns)  # noqa: S102 - the test's own law
    return ns["omega"]


def test_flow_and_loom_are_nan_unless_rates_and_the_weights_mark_neighbours(tmp_path):
    seen = []

    def spy(m, k):
        seen.append(m)
        return 0.0

    cfg, _ = _cfg(tmp_path)
    decide_custom(cfg, spy, _M.of([0.1, 0.2], [1.0, 2.0], [0.3, 0.4], [-0.1, 0.1]), 0.25, 2.0)
    m = seen[-1]
    assert m.bearing.shape == m.range.shape == m.weights.shape == (2,) and list(m.weights) == [1.0, 1.0]
    assert (m.speed, m.omega_self, m.t) == (cfg.speed, 0.25, 2.0)
    assert list(m.flow) == [0.3, 0.4]  # the estimator's (NaN there unless law.rates)
    decide_custom(cfg, spy, [], 0.0, 3.0)  # no neighbour in sight: (0,) arrays
    assert seen[-1].bearing.shape == (0,)


def test_the_built_in_law_decides_as_before(tmp_path):
    # the built-in (19) and the custom (19) give the same command on the same measurements
    from fleet.config import resolve

    exp19 = resolve(load_experiment(FIG08))
    own = resolve(load_experiment(CUSTOM / "fig08_custom19.yaml"))
    meas = _M.of([0.3, -1.2, 2.5, 0.01], [0.5, 1.0, 1.5, 2.0])
    a = decide(agent_config_for(exp19, "run", "r1"), meas, 0.0)
    b = decide_custom(agent_config_for(own, "run", "r1"), custom.load(own.law), meas, 0.0, 0.0)
    assert (a.v, a.omega) == (b.v, b.omega)


def test_the_cycle_is_directed_in_the_graph_the_agents_and_the_acl():
    g = make_graph("cycle", 4)
    assert g.directed and g.neighbours(0) == (1,) and g.neighbours(3) == (0,)
    a = g.adjacency()
    assert a[0, 1] == 1 and a[1, 0] == 0 and a.sum() == 4
    assert g.is_connected() and g.mean_degree() == 1.0
    exp = load_experiment(CUSTOM / "pursuit.yaml")
    from fleet.config import resolve
    from fleet.run.router import neighbours_of

    nb = neighbours_of(exp)
    assert nb == {"r1": ["r2"], "r2": ["r3"], "r3": ["r4"], "r4": ["r5"], "r5": ["r1"]}
    assert agent_config_for(resolve(exp), "x", "r5").neighbours == ["r1"]
    cfg = acl.acl_config("x", exp.robots.id_list(), nb)
    from tests.unit.test_acl import allowed

    from fleet.wire import keys

    subs = allowed(cfg, "robot-r1", "declare_subscriber", "ingress")
    assert keys.position("x", "r2") in subs and keys.position("x", "r5") not in subs


def test_directed_edges_from_the_yaml(tmp_path):
    path = experiment(tmp_path, topology={"kind": "edges", "directed": True,
                                          "edges": [["r1", "r2"], ["r2", "r1"], ["r3", "r1"], ["r4", "r3"]]})
    g = load_experiment(path).graph()
    assert g.directed and g.neighbours(0) == (1,) and g.neighbours(2) == (0,) and g.neighbours(1) == (0,)
    # a directed edge list that leaves a robot apart is refused like an undirected one
    bad = experiment(tmp_path, topology={"kind": "edges", "directed": True, "edges": [["r1", "r2"], ["r3", "r4"]]})
    with pytest.raises(Exception, match="not connected"):
        load_experiment(bad)
    with pytest.raises(Exception, match="directed is for kind edges"):
        load_experiment(experiment(tmp_path, topology={"kind": "ring", "directed": True}))


def test_a_fault_in_fleet_sim_stops_the_robot_and_fails_the_run_naming_it(tmp_path, capsys):
    # the law fails on robot r2's row only, after t = 1 s (rows: (n,) outputs in fleet sim)
    src = """
    import numpy as np
    def omega(m, k):
        out = k * np.sum(np.where(m.weights != 0, m.weights * m.bearing, 0.0), axis=-1)
        if np.ndim(out) == 1 and m.t > 1.0:
            out = out.copy()
            out[1] = np.nan
        return out
    """
    path = experiment(tmp_path, src)
    code = main(["sim", str(path), "--out", str(tmp_path / "sim.mcap")])
    out = capsys.readouterr().out
    assert code == 1
    assert "FAILED     robot r2: its law failed on" in out and "law_nonfinite" in out
    # and from the file alone
    from fleet.analysis.report import analyze

    s = analyze(tmp_path / "sim.mcap")
    assert s["verdict"] == "failed" and any("robot r2" in f for f in s["failures"])
