"""fleet sweep: run a sweep's grid on a Dask cluster, keep every finished row, draw the maps.

The cluster is the one at ``scheduler`` (tcp://HOST:PORT, its workers with fleet installed)
or a local cluster of worker processes (spawned, one thread each) started here. Points are
grouped into chunks of one batch structure, so a worker runs each chunk as one array program
(fleet.sim.simulate_batch); networked points go one at a time, ``parallel`` at once. Each
finished chunk is appended to the journal (fleet.sweep.table) before the next is awaited:
interrupted and rerun with the same output, a sweep runs only what is missing. In this
process, a first SIGINT lets the chunk in progress finish and be journaled, then stops the
sweep (exit 130), and a second stops it at once. On a cluster, SIGINT stops it at once.
"""

from __future__ import annotations

import importlib.util
import json
import logging
import math
import signal
import sys
import threading
import time
from collections import defaultdict
from pathlib import Path

from fleet.sweep import maps, table
from fleet.sweep.spec import Point, SweepSpec
from fleet.sweep.worker import run_chunk


SCHEDULER_TIMEOUT_S = 10


def batch_key(p: Point) -> str:
    """Points that fleet.sim.simulate_batch can run together share this."""
    from fleet.sim import batch_shape
    from fleet.sweep.spec import experiment_of

    return repr(batch_shape(experiment_of(p)))


def chunks(points: list[Point], workers: int, networked: bool) -> list[list[Point]]:
    if networked:
        return [[p] for p in points]
    groups: dict[str, list[Point]] = defaultdict(list)
    for p in points:
        groups[batch_key(p)].append(p)
    out = []
    for group in groups.values():
        # enough chunks to keep every worker busy, each as large a batch as that allows (<= 64)
        size = max(1, min(64, math.ceil(len(group) / (4 * max(1, workers)))))
        out += [group[k:k + size] for k in range(0, len(group), size)]
    return out


class Interrupt:
    """SIGINT while a sweep runs in this process: the first is noted, and the sweep stops
    (KeyboardInterrupt) at the next check, once the chunk in progress is journaled; a second
    stops it at once. Where the signal lands then never decides what is kept."""

    def __init__(self):
        self.asked = False
        self._old = None

    def __enter__(self) -> "Interrupt":
        if threading.current_thread() is threading.main_thread():
            self._old = signal.signal(signal.SIGINT, self._on)
        return self

    def _on(self, _signum, _frame) -> None:
        if self.asked:
            raise KeyboardInterrupt
        self.asked = True
        print("fleet sweep: interrupted; finishing the chunk in progress (Ctrl-C again to stop now)",
              file=sys.stderr, flush=True)

    def check(self) -> None:
        if self.asked:
            raise KeyboardInterrupt

    def __exit__(self, *exc) -> None:
        if self._old is not None:
            signal.signal(signal.SIGINT, self._old)


class _ClusterInterrupt(BaseException):
    """SIGINT while a cluster sweep waits on its futures. Not a KeyboardInterrupt: distributed's
    sync() answers one by scheduling a cancel that can run before the future it cancels exists
    (a NameError traceback from tornado's loop, distributed 2026.11, CI 2026-12-21). Nothing
    catches this one on the way out; the client's close cancels what is left."""


class ClusterInterrupt:
    """SIGINT stops a cluster sweep's wait at once, as _ClusterInterrupt (then KeyboardInterrupt
    from run, once the client is closed)."""

    def __enter__(self) -> "ClusterInterrupt":
        main = threading.current_thread() is threading.main_thread()
        self._old = signal.signal(signal.SIGINT, self._on) if main else None
        return self

    @staticmethod
    def _on(_signum, _frame) -> None:
        raise _ClusterInterrupt

    def __exit__(self, *exc) -> None:
        if self._old is not None:
            signal.signal(signal.SIGINT, self._old)


class Bar:
    """A one-line progress bar on stderr (a line every tenth when not a terminal)."""

    def __init__(self, total: int, done: int, quiet: bool = False):
        self.total, self.done, self.failed, self.errors = total, done, 0, 0
        self.start = time.monotonic()
        self.fresh = 0
        self.quiet = quiet
        self.tty = sys.stderr.isatty()
        self._last_tenth = -1

    def update(self, rows: list[dict]) -> None:
        self.done += len(rows)
        self.fresh += len(rows)
        self.errors += sum(bool(r.get("error")) for r in rows)
        self.failed += sum(not r.get("error") and not r.get("passed") for r in rows)
        self.show()

    def line(self) -> str:
        el = time.monotonic() - self.start
        rate = self.fresh / el if el > 0 else 0.0
        left = (self.total - self.done) / rate if rate > 0 else math.nan
        filled = int(30 * self.done / max(1, self.total))
        eta = f"{left:.0f} s" if math.isfinite(left) else "?"
        return (f"[{'#' * filled}{'.' * (30 - filled)}] {self.done}/{self.total} runs, {rate:.1f} runs/s, "
                f"eta {eta}, {self.failed} not passed, {self.errors} errors")

    def show(self, end: bool = False) -> None:
        if self.quiet:
            return
        tenth = int(10 * self.done / max(1, self.total))
        if self.tty:
            print("\r" + self.line(), end="\n" if end else "", file=sys.stderr, flush=True)
        elif end or tenth != self._last_tenth:
            self._last_tenth = tenth
            print(self.line(), file=sys.stderr, flush=True)


def open_client(scheduler: str | None, workers: int):
    """(client, cluster or None): the given scheduler, or a local cluster of processes."""
    from dask.distributed import Client, LocalCluster

    from fleet.errors import StartupError

    if scheduler:
        try:
            return Client(scheduler, timeout=f"{SCHEDULER_TIMEOUT_S}s"), None
        except (OSError, TimeoutError, ValueError) as exc:
            raise StartupError(f"--scheduler {scheduler}: cannot reach the Dask scheduler within "
                               f"{SCHEDULER_TIMEOUT_S} s ({type(exc).__name__}: {str(exc)[:200]})") from None
    # the workers start with SIGINT ignored: a terminal's Ctrl-C reaches the whole group, and it
    # is the sweep's to act on (it closes them); else each worker prints a traceback as it dies
    main = threading.current_thread() is threading.main_thread()
    old = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
    try:
        # silence_logs CRITICAL: a worker busy with its chunk when the sweep is stopped outlives
        # the scheduler and logs a heartbeat traceback (ERROR) as it goes; what a point or a
        # worker got wrong reaches the sweep as the point's error row or as the future's exception
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                               silence_logs=logging.CRITICAL)
    finally:
        if main:
            signal.signal(signal.SIGINT, old)
    return Client(cluster), cluster


def ship_laws(client, points: list[Point]) -> None:
    """Every custom law the points use, sent to the cluster's workers (Client.upload_file: a
    single-file module lands on each worker's path) and imported there, checked by its sha256;
    StartupError in one line naming the worker and what to install where, before any point runs."""
    from fleet.errors import StartupError
    from fleet.sweep.worker import law_check

    laws = {(law["function"].partition(":")[0], law["file"], law["sha256"])
            for p in points if (law := p.experiment.get("law", {})).get("name") == "custom"}
    for module, file, sha in sorted(laws):
        if "." not in module and Path(file).name != "__init__.py":
            client.upload_file(file, load=False)
        answers = client.run(law_check, module, file, sha)
        bad = {w: why for w, why in answers.items() if why}
        if bad:
            worker, why = sorted(bad.items())[0]
            raise StartupError(f"law {module} cannot be imported on Dask worker {worker} ({len(bad)} of "
                               f"{len(answers)} workers): {why}; install it on every worker (pip install, or "
                               f"{Path(file).name} on its PYTHONPATH)")


def run(spec: SweepSpec, points: list[Point], out: Path, scheduler: str | None = None, workers: int = 2,
        networked: bool = False, in_process: bool = False, limit: int | None = None, quiet: bool = False) -> dict:
    """Run what the journal lacks; write rows.csv, rows.parquet and the maps. Returns a report."""
    out = Path(out)
    journal = table.Journal(out)
    have = journal.read()
    mode = "run" if networked else "sim"
    done = {pid for pid, r in have.items() if not r.get("error") and r.get("mode") == mode}
    missing = [p for p in points if p.id not in done]
    pending = missing if limit is None else missing[:limit]
    (out / "sweep.json").write_text(json.dumps({"name": spec.name, "points": len(points), "mode": mode,
                                                "axes": spec.values()}, indent=2, default=str))
    work = chunks(pending, workers, networked)
    runs_dir = str(out / "runs")
    distributed = not in_process and bool(work)
    client, cluster = open_client(scheduler, workers) if distributed else (None, None)
    if client is not None:
        try:
            ship_laws(client, pending)
        except BaseException:
            client.close()
            if cluster is not None:
                cluster.close()
            raise
    bar = Bar(len(points), len(points) - len(missing), quiet)
    bar.show()
    t0 = time.monotonic()
    if not distributed:
        with Interrupt() as stop:  # a first SIGINT lets the chunk in progress finish
            for c in work:
                rows = run_chunk([p.model_dump() for p in c], networked, runs_dir)
                journal.append(rows)
                bar.update(rows)
                stop.check()
    else:  # SIGINT stops the wait at once: a terminal's Ctrl-C may have stopped local workers too
        from dask.distributed import as_completed

        try:
            with ClusterInterrupt():
                futures = [client.submit(run_chunk, [p.model_dump() for p in c], networked, runs_dir, pure=False)
                           for c in work]
                for fut in as_completed(futures):
                    rows = fut.result()
                    journal.append(rows)
                    bar.update(rows)
        except _ClusterInterrupt:
            raise KeyboardInterrupt from None
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    bar.show(end=True)
    wall = time.monotonic() - t0
    return finish(spec, points, out, mode) | {"ran": len(pending), "skipped": len(points) - len(missing),
                                              "wall_s": wall}


def finish(spec: SweepSpec, points: list[Point], out: Path, mode: str) -> dict:
    """The tables and maps from the journal's rows of this grid."""
    have = table.Journal(out).read()
    rows = [have[p.id] for p in points if p.id in have and have[p.id].get("mode") == mode]
    report = {"rows": len(rows), "points": len(points), "files": []}
    if not rows:
        return report
    files = [table.write_csv(rows, out / "rows.csv"), table.write_parquet(rows, out / "rows.parquet")]
    complete = [r for r in rows if not r.get("error")]
    if importlib.util.find_spec("matplotlib") is None:  # the plots extra
        report["note"] = "no maps: matplotlib is not installed (pip install fleet[plots])"
    else:
        for a, b in spec.heatmaps:
            files += maps.heatmaps(complete, a, b, spec.name, out)
        axis = spec.polygons or next((a for a in spec.axes if a != "seed"), None)
        poly = maps.polygons(complete, axis, spec.name, out)
        if poly is not None:
            files.append(poly)
    report.update(files=[str(f) for f in files], passed=sum(bool(r.get("passed")) for r in complete),
                  errors=len(rows) - len(complete))
    return report
