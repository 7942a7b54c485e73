"""fleet sweep on a real local Dask cluster of worker processes: rows, maps, resume, networked."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading

import pyarrow.parquet as pq
import pytest

from fleet.sim import simulate
from fleet.sweep.outcome import outcome
from fleet.sweep.spec import experiment_of, load_sweep
from fleet.sweep.table import Journal
from tests.integration.conftest import ROOT

pytestmark = pytest.mark.integration
BASE = ROOT / "configs" / "paper" / "fig08_circle_complete.yaml"


def sweep_file(tmp_path, axes: str, set_: str = "{duration_s: 10}", name="t") -> str:
    p = tmp_path / f"{name}.yaml"
    p.write_text(f"name: {name}\nbase: {BASE}\nset: {set_}\naxes:\n{axes}\nheatmaps: [[kappa, seed]]\n")
    return str(p)


def fleet(*args, timeout=300, **kw):
    return subprocess.run([sys.executable, "-m", "fleet", *args], capture_output=True, text=True, timeout=timeout,
                          cwd=ROOT, **kw)


@pytest.mark.slow
def test_a_sweep_on_a_local_cluster_gives_each_point_what_fleet_sim_gives_alone(tmp_path):
    path = sweep_file(tmp_path, "  kappa: [0.05, 0.5]\n  fov: [120, 360]\n  seed: {count: 2}")
    out = fleet("sweep", path, "--out", str(tmp_path / "o"), "--workers", "2")
    assert out.returncode == 0, out.stdout + out.stderr
    assert "local Dask cluster of 2 processes" in out.stdout and "ran 8, skipped 0" in out.stdout
    rows = Journal(tmp_path / "o").read()
    _, points = load_sweep(path)
    assert set(rows) == {p.id for p in points}
    for p in points:  # the batched, distributed row is the experiment alone
        e = experiment_of(p)
        r = simulate(e)
        want = outcome(e, r.t, r.xy, r.theta, r.counts, r.contacts, r.v)
        got = rows[p.id]
        assert {k: got[k] for k in want} == want and got["p.fov"] == p.params["fov"]
    table = pq.read_table(tmp_path / "o" / "rows.parquet").to_pylist()
    assert len(table) == 8 and {type(r["final_R"]) for r in table} == {float}
    assert (tmp_path / "o" / "rows.csv").read_text().count("\n") == 9
    for what in ("success", "loose", "settling"):
        assert (tmp_path / "o" / f"t-{what}-kappa-seed.png").stat().st_size > 5000
    again = fleet("sweep", path, "--out", str(tmp_path / "o"), "--in-process")
    assert again.returncode == 0 and "ran 0, skipped 8" in again.stdout, again.stdout


@pytest.mark.slow
def test_an_interrupted_sweep_rerun_runs_only_what_is_missing(tmp_path):
    path = sweep_file(tmp_path, "  kappa: [0.05, 0.1, 0.2, 0.5]\n  seed: {count: 16}", "{duration_s: 20}")
    out = tmp_path / "o"
    # in this process, 4 chunks of 16: the next chunk is computed only after the last one's
    # progress line, so the SIGSTOP below lands while a chunk is being computed, not journaled
    proc = subprocess.Popen([sys.executable, "-m", "fleet", "sweep", path, "--out", str(out), "--workers", "1",
                             "--in-process"],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    journal = Journal(out)
    watchdog = threading.Timer(120, proc.kill)  # the deadline of the wait below
    watchdog.start()
    for line in proc.stderr:  # the progress bar: a line once the first chunk is in the journal
        if re.search(r"\] [1-9]\d*/64 runs", line):
            break
    # freeze the sweep where it is, interrupt it, let it go: the first SIGINT lets the chunk in
    # progress finish and be journaled, then the sweep stops (where the signal lands does not
    # matter; and the sweep takes SIGINT even when started with it ignored, which is how CI once
    # saw all 64 runs finish after the signal)
    os.kill(proc.pid, signal.SIGSTOP)
    watchdog.cancel()
    first = len(journal.read())
    proc.send_signal(signal.SIGINT)
    os.kill(proc.pid, signal.SIGCONT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted; finishing the chunk in progress" in err, err  # the first SIGINT lets it finish
    done = len(journal.read())
    assert 0 < first <= done <= first + 16 < 64, (first, done)  # at most the chunk in progress more
    again = fleet("sweep", path, "--out", str(out), "--workers", "1", "--quiet")
    assert again.returncode == 0, again.stdout + again.stderr
    assert f"ran {64 - done}, skipped {done}" in again.stdout, again.stdout
    lines = journal.path.read_text().splitlines()
    assert len(journal.read()) == 64 and len(lines) == 64  # nothing ran twice


@pytest.mark.slow
def test_ctrl_c_on_a_local_cluster_sweep_stops_it_with_130_and_keeps_what_finished(tmp_path):
    """SIGINT to the whole process group, as a terminal's Ctrl-C sends it: the local Dask
    workers get it too (their chunks will never finish), and the sweep ends at once as
    interrupted, without a traceback, keeping what finished, even when it was started with
    SIGINT ignored."""
    path = sweep_file(tmp_path, "  kappa: [0.05, 0.1, 0.2, 0.5]\n  seed: {count: 16}", "{duration_s: 60}")
    out = tmp_path / "o"
    # started with SIGINT ignored, as a shell script's background job (or a CI runner's) is:
    # that once made the signal a no-op, and the sweep ran to its end
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        proc = subprocess.Popen([sys.executable, "-m", "fleet", "sweep", path, "--out", str(out), "--workers", "2"],
                                cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                start_new_session=True)
    finally:
        signal.signal(signal.SIGINT, old)
    watchdog = threading.Timer(180, proc.kill)
    watchdog.start()
    for line in proc.stderr:  # the first chunk is journaled
        if re.search(r"\] [1-9]\d*/64 runs", line):
            break
    watchdog.cancel()
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "Traceback" not in err, err
    done = len(Journal(out).read())
    assert 0 < done < 64, done


@pytest.mark.slow
def test_a_networked_sweep_runs_fleet_run_in_lockstep_and_equals_the_sim_sweep(tmp_path):
    set_ = "{duration_s: 8, noise.enabled: false, integrator: zoh, record.truth_hz: 20.0}"
    path = sweep_file(tmp_path, "  kappa: [0.05]\n  seed: {count: 2}", set_)
    net = fleet("sweep", path, "--out", str(tmp_path / "net"), "--networked", "--parallel", "2", timeout=600)
    assert net.returncode == 0, net.stdout + net.stderr
    sim = fleet("sweep", path, "--out", str(tmp_path / "sim"), "--in-process")
    assert sim.returncode == 0, sim.stdout + sim.stderr
    a, b = Journal(tmp_path / "net").read(), Journal(tmp_path / "sim").read()
    assert set(a) == set(b) and len(a) == 2
    for pid in a:
        assert a[pid]["mode"] == "run" and a[pid]["cmd_missing"] == 0 and a[pid]["run_exit"] in (0, 1)
        assert (tmp_path / "net" / "runs" / pid / "run.mcap").is_file()
        for k in ("final_R", "closest_approach", "final_centre_spread"):
            assert abs(a[pid][k] - b[pid][k]) < 1e-9, (k, a[pid][k], b[pid][k])


def test_a_sweep_on_a_running_scheduler_given_by_address(tmp_path):
    """--scheduler tcp://HOST:PORT: the cluster someone started (here: a scheduler and a worker
    process on loopback), not one of fleet's own."""
    from dask.distributed import LocalCluster

    path = sweep_file(tmp_path, "  kappa: [0.05, 0.1]\n  seed: {count: 2}")
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster:
        address = cluster.scheduler_address
        assert address.startswith("tcp://127.0.0.1:")
        out = fleet("sweep", path, "--out", str(tmp_path / "o"), "--scheduler", address)
        # the cluster served the tasks: its scheduler saw them
        seen = cluster.scheduler.task_prefixes
    assert out.returncode == 0, out.stdout + out.stderr
    assert f"on {address}" in out.stdout and "ran 4, skipped 0" in out.stdout
    assert "run_chunk" in seen, list(seen)
    assert len(Journal(tmp_path / "o").read()) == 4
