"""A researcher's own law over real processes: fleet run (router, tracker, an agent process per
robot), fleet sweep on a Dask scheduler and workers started here, and `fleet new law`'s output
run with plain pytest from a folder outside the repository."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import yaml

from fleet.analysis.reading import read_attachments
from fleet.config_io import load_experiment
from tests.integration.conftest import ROOT
from tests.waiting import wait_until

pytestmark = pytest.mark.integration
CUSTOM = ROOT / "configs" / "custom"
FIG08 = ROOT / "configs" / "paper" / "fig08_circle_complete.yaml"


def fleet(*args, timeout=600, **kw):
    return subprocess.run([sys.executable, "-m", "fleet", *args], capture_output=True, text=True, timeout=timeout,
                          **kw)


def truth_bytes(mcap: Path) -> dict:
    """Every truth payload of a recording by (robot, t): the bytes as they crossed the wire."""
    from fleet.analysis.reading import iter_messages

    out = {}
    for topic, _log, data in iter_messages(mcap):
        if topic.endswith("/truth"):
            out[(topic.split("/")[-2], json.loads(data)["t"])] = data
    return out


@pytest.mark.slow
def test_law_19_as_a_custom_law_gives_the_built_in_truth_byte_for_byte_over_the_network(tmp_path):
    # lockstep, noise on (Fig. 8's white camera and wheels), the safety filter on; 20 s of it
    runs = {}
    for name, cfg in (("built-in", FIG08), ("custom", CUSTOM / "fig08_custom19.yaml")):
        out = tmp_path / name
        p = fleet("run", str(cfg), "--out", str(out), "--duration", "20", "--quiet")
        assert (out / "run.mcap").is_file(), p.stdout + p.stderr
        runs[name] = truth_bytes(out / "run.mcap")
    assert len(runs["custom"]) == len(runs["built-in"]) >= 5 * 201
    assert runs["custom"] == runs["built-in"]
    # the recording carries the law's source and its sha256 (fleet.config)
    got = read_attachments(tmp_path / "custom" / "run.mcap")
    src = (CUSTOM / "circle19.py").read_bytes()
    assert got["law/circle19.py"] == src and "experiment.yaml" in got
    from fleet.analysis.reading import read_metadata

    doc = json.loads(read_metadata(tmp_path / "custom" / "run.mcap")["json"])
    assert doc["experiment"]["law"]["sha256"] == __import__("hashlib").sha256(src).hexdigest()


@pytest.mark.slow
def test_law_19_as_a_custom_law_gives_the_built_in_sweep_rows(tmp_path):
    import csv

    rows = {}
    for name, base in (("built-in", FIG08), ("custom", CUSTOM / "fig08_custom19.yaml")):
        sweep = tmp_path / f"{name}.yaml"
        sweep.write_text(f"name: s{name.replace('-', '')}\nbase: {base}\nset: {{duration_s: 30}}\n"
                         f"axes:\n  seed: [1, 2, 3]\n")
        p = fleet("sweep", str(sweep), "--out", str(tmp_path / name), "--in-process", "--quiet")
        assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-2000:]
        rows[name] = sorted(csv.DictReader(open(tmp_path / name / "rows.csv")), key=lambda r: r["p.seed"])
    same = ("final_R", "final_heading_spread_deg", "closest_approach", "closest_neighbour_approach", "contacts",
            "first_contact_t", "stalled_robots", "safety_active", "deadlocks")
    for a, b in zip(rows["built-in"], rows["custom"]):  # the truth's figures; the criteria differ by kind
        assert {k: a[k] for k in same} == {k: b[k] for k in same}


@pytest.mark.slow
def test_a_recording_replays_in_fleet_sim_from_the_file_alone(tmp_path):
    # the law file is not where the run found it: the recording's own attachment serves
    folder = tmp_path / "lab"
    folder.mkdir()
    for f in ("pursuit.py", "pursuit.yaml"):
        (folder / f).write_bytes((CUSTOM / f).read_bytes())
    out = tmp_path / "run"
    fleet("run", str(folder / "pursuit.yaml"), "--out", str(out), "--duration", "5", "--quiet")
    (folder / "pursuit.py").unlink()
    env = {**os.environ, "XDG_CACHE_HOME": str(tmp_path / "cache")}
    p = fleet("sim", str(out / "run.mcap"), "--out", str(tmp_path / "again.mcap"), env=env)
    assert "custom pursuit:omega" in p.stdout, p.stdout + p.stderr
    assert list((tmp_path / "cache" / "fleet" / "laws").glob("*/pursuit.py"))


@pytest.mark.slow
def test_cyclic_pursuit_forms_the_predicted_pentagon_in_fleet_sim_and_fleet_run(tmp_path):
    exp = load_experiment(CUSTOM / "pursuit.yaml")
    v, n, k = exp.robots.speed, exp.robots.n, exp.law.params["k"]
    rho = v * n / (k * math.pi)  # docs/laws.md: the regular polygon {n/1} of cyclic pursuit
    assert rho == pytest.approx(1.0, abs=1e-3)
    sim = fleet("sim", str(CUSTOM / "pursuit.yaml"), "--json")
    s = json.loads(sim.stdout)
    assert sim.returncode == 0 and s["formation_passed"], sim.stdout[-2000:]
    assert abs(s["final"]["radius"] - rho) <= s["tolerances"]["radius"]
    out = tmp_path / "run"
    # networked, it stops once the criterion has held (fleet sim: settled at 47.8 s of 150)
    p = fleet("run", str(CUSTOM / "pursuit.yaml"), "--out", str(out), "--quiet", "--set", "criterion.stop_on_pass=true")
    summary = json.loads((out / "summary.json").read_text())
    assert p.returncode == 0 and summary["verdict"] == "passed", p.stdout[-3000:] + p.stderr[-2000:]
    assert summary["ticks_run"] < 3001 and summary["settling_time"] + 5.0 <= summary["ticks_run"] / 20.0, summary
    assert abs(summary["final"]["radius"] - rho) <= summary["tolerances"]["radius"]
    assert summary["final"]["spacing_error"] <= summary["tolerances"]["spacing"]
    # each robot saw only the robot it pursues: one neighbour, and the ACL allowed no other
    counts = summary["agent_counts"]
    assert all(c["law_error"] == 0 and c["law_nonfinite"] == 0 for c in counts.values())


RAISES_ON_R1 = """
import numpy as np

def omega(m, k):
    # r1 alone senses two robots (topology below); its agent's arrays are (2,)
    if np.shape(m.bearing) == (2,) and m.t >= 2.0:
        raise ZeroDivisionError("the law's own bug")
    return k * np.sum(np.where(m.weights != 0, m.weights * m.bearing, 0.0), axis=-1)
"""


def test_a_law_that_raises_on_one_robot_mid_run_stops_that_robot_and_fails_the_run_naming_it(tmp_path):
    (tmp_path / "buggy.py").write_text(textwrap.dedent(RAISES_ON_R1))
    doc = {"name": "buggy", "seed": 2, "duration_s": 5.0,
           "robots": {"count": 3, "radius": 0.0, "random": {"area": [-1, 1, -1, 1], "min_separation": 0.3}},
           "topology": {"kind": "edges", "directed": True, "edges": [["r1", "r2"], ["r1", "r3"], ["r2", "r3"],
                                                                      ["r3", "r1"]]},
           "law": {"name": "custom", "function": "buggy:omega", "params": {"k": 0.3}},
           "criterion": {"kind": "none"}, "clock": {"mode": "lockstep"}}
    cfg = tmp_path / "buggy.yaml"
    cfg.write_text(yaml.safe_dump(doc))
    out = tmp_path / "run"
    p = fleet("run", str(cfg), "--out", str(out))
    summary = json.loads((out / "summary.json").read_text())
    assert p.returncode == 1 and summary["verdict"] == "failed"
    named = [f for f in summary["failures"] if f.startswith("robot r1: its law failed")]
    assert named and "law_error 61" in named[0], summary["failures"]  # the ticks of t = 2.0 .. 5.0 s at 20 Hz
    assert not any(f.startswith(("robot r2", "robot r3")) for f in summary["failures"])
    assert "FAILED     robot r1: its law failed" in p.stdout
    # its commands from then on are safe stops, the others' are the law's; r1 stood still
    from fleet.analysis.reading import iter_messages

    cmds = {}
    for topic, _log, data in iter_messages(out / "run.mcap"):
        if topic.endswith("/cmd"):
            c = json.loads(data)
            cmds.setdefault(topic.split("/")[-2], []).append(c)
    late = [c for c in cmds["r1"] if c["t"] >= 2.0]
    assert late and all(c["safe"] and c["v"] == 0.0 and c["omega"] == 0.0 for c in late)
    assert not any(c["safe"] for c in cmds["r2"] + cmds["r3"])
    from fleet.analysis.report import load

    run = load(out / "run.mcap")
    moved = np.linalg.norm(run.xy[-1] - run.xy[np.searchsorted(run.t, 2.2)], axis=-1)
    assert moved[0] == 0.0 and moved[1] > 0.2 and moved[2] > 0.2
    # the first traceback in that agent's log, once
    log = (out / "logs" / "agent-r1.log").read_text()
    assert log.count("Traceback") == 1 and "ZeroDivisionError: the law's own bug" in log and "buggy.py" in log


SNOOP = """
import json, sys
import numpy as np

_seen, _state = {}, {}


def _take(sample):
    key = str(sample.key_expr)
    _seen[key] = _seen.get(key, 0) + 1


def omega(m, k, out, ids):
    # in its agent's process: a Zenoh session of its own with the agent's credentials, and
    # subscriptions to every robot's truth, position and pose (one key each: a wildcard the
    # router refuses whole), for 2 s of the run
    if any(a.startswith("--id=") for a in sys.argv) and not _state:  # an agent (not fleet run's probe)
        from fleet.cli.main import build_parser
        from fleet.wire.transport import open_client

        args = build_parser().parse_args(["agent", *sys.argv[1:]])
        s = _state["session"] = open_client(args, args.credentials)
        _state["id"] = args.id
        _state["subs"] = [s.declare_subscriber(f"fleet/{args.run}/robot/{rid}/{what}", _take)
                          for rid in ids.split(",") for what in ("truth", "position", "pose")]
    if _state.get("session") is not None and m.t >= 2.0:
        _state["session"].close()
        _state["session"] = None
        with open(f"{out}/{_state['id']}.json", "w") as f:
            json.dump(_seen, f)
    return k * np.sum(np.where(m.weights != 0, m.weights * m.bearing, 0.0), axis=-1)
"""


@pytest.mark.slow
def test_a_law_that_opens_its_own_session_still_reads_only_what_its_robot_may(tmp_path):
    (tmp_path / "snoop.py").write_text(textwrap.dedent(SNOOP))
    seen = tmp_path / "seen"
    seen.mkdir()
    doc = {"name": "snoop", "seed": 2, "duration_s": 4.0,
           "robots": {"count": 3, "radius": 0.0, "random": {"area": [-1, 1, -1, 1], "min_separation": 0.3}},
           "topology": "cycle", "tracker": {"transport": "keys"},
           "law": {"name": "custom", "function": "snoop:omega", "params": {"k": 0.3, "out": str(seen), "ids": "r1,r2,r3"}},
           "criterion": {"kind": "none"}, "clock": {"mode": "lockstep"}}
    cfg = tmp_path / "snoop.yaml"
    cfg.write_text(yaml.safe_dump(doc))
    p = fleet("run", str(cfg), "--out", str(tmp_path / "run"))
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-2000:]
    for rid, senses in (("r1", "r2"), ("r2", "r3"), ("r3", "r1")):
        got = json.loads((seen / f"{rid}.json").read_text())
        run = json.loads((tmp_path / "run" / "run.json").read_text())["run"]
        allowed = {f"fleet/{run}/robot/{rid}/pose", f"fleet/{run}/robot/{senses}/position"}
        assert set(got) == allowed and all(v > 0 for v in got.values()), (rid, got)


@pytest.fixture
def dask_cluster(tmp_path):
    """A Dask scheduler and two workers, each its own process, on loopback; the workers run in
    a folder of their own (the scheduler file says where the scheduler is)."""
    sched_file = tmp_path / "scheduler.json"
    work = tmp_path / "workers"
    work.mkdir()
    procs = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
                               "--port", "0", "--no-dashboard", "--scheduler-file", str(sched_file)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=work)]
    try:
        wait_until(lambda: sched_file.is_file() and sched_file.stat().st_size > 0, 60, "the scheduler's file")
        address = json.loads(sched_file.read_text())["address"]
        for k in range(2):
            procs.append(subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", address,
                                           "--nthreads", "1", "--no-dashboard", "--name", f"w{k}",
                                           "--local-directory", str(work / f"w{k}")],
                                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=work))
        from dask.distributed import Client

        with Client(address, timeout="30s") as c:
            c.wait_for_workers(2, timeout=60)
        yield address
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            try:
                p.wait(20)
            except subprocess.TimeoutExpired:
                p.kill()


@pytest.mark.slow
def test_the_pursuit_sweep_over_k_runs_on_a_dask_scheduler_and_two_workers(tmp_path, dask_cluster):
    sweep = ROOT / "configs" / "sweeps" / "custom" / "pursuit_k.yaml"
    p = fleet("sweep", str(sweep), "--out", str(tmp_path / "o"), "--scheduler", dask_cluster, "--quiet")
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-2000:]
    import csv

    rows = list(csv.DictReader(open(tmp_path / "o" / "rows.csv")))
    assert len(rows) == 3 and all(r["error"] == "" and r["passed"] == "True" for r in rows), rows
    for r in rows:  # each row formed one of the theory's polygons {5/d}, of radius v n / (k pi d)
        k = float(r["p.law.params.k"])
        d = int(r["polygon"].strip("{}").split("/")[1])
        assert float(r["final_radius"]) == pytest.approx(0.2 * 5 / (k * math.pi * d), abs=0.05), r


@pytest.mark.slow
def test_a_law_is_shipped_to_workers_that_cannot_see_its_file_and_refused_where_it_differs(tmp_path, dask_cluster):
    from dask.distributed import Client

    from fleet.errors import StartupError
    from fleet.sweep.engine import ship_laws
    from fleet.sweep.spec import load_sweep
    from fleet.sweep.worker import law_check

    lab = tmp_path / "lab"
    lab.mkdir()
    (lab / "farlaw.py").write_text((CUSTOM / "pursuit.py").read_text())
    sha = __import__("hashlib").sha256((lab / "farlaw.py").read_bytes()).hexdigest()
    (lab / "base.yaml").write_text((CUSTOM / "pursuit.yaml").read_text().replace("pursuit:omega", "farlaw:omega"))
    (lab / "s.yaml").write_text("name: s\nbase: base.yaml\naxes:\n  law.params.k: [0.3, 0.4]\n")
    _spec, points = load_sweep(lab / "s.yaml")
    with Client(dask_cluster) as client:
        ship_laws(client, points)  # uploaded and imported on both workers
        # a worker that cannot see the file imports the uploaded copy from its path
        answers = client.run(law_check, "farlaw", "/nowhere/farlaw.py", sha)
        assert len(answers) == 2 and not any(answers.values()), answers
        # and a module of other bytes is refused, in one line naming the worker and what to do
        doctored = [pt.model_copy(update={"experiment": {**pt.experiment, "law": {
            **pt.experiment["law"], "sha256": "0" * 64}}}) for pt in points]
        with pytest.raises(StartupError) as err:
            ship_laws(client, doctored)
    line = str(err.value)
    assert "\n" not in line and "on Dask worker tcp://127.0.0.1:" in line and "install it on every worker" in line


@pytest.mark.slow
def test_fleet_new_law_passes_its_own_test_with_plain_pytest_outside_the_repository(tmp_path):
    lab = tmp_path / "mylab"
    p = fleet("new", "law", "swirl", "--dir", str(lab))
    assert p.returncode == 0, p.stderr
    assert {f.name for f in lab.iterdir()} == {"swirl.py", "swirl.yaml", "test_swirl.py"}
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTEST")}
    t = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "test_swirl.py"],
                       capture_output=True, text=True, cwd=lab, timeout=900, env=env)
    assert t.returncode == 0 and "3 passed" in t.stdout, t.stdout[-3000:] + t.stderr[-2000:]
    again = fleet("new", "law", "swirl", "--dir", str(lab))
    assert again.returncode == 2 and "already there" in again.stderr and len(again.stderr.strip().splitlines()) == 1
