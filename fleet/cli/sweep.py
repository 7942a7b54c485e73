"""fleet sweep SWEEP.yaml: a grid of experiments on a Dask cluster, as rows and maps."""

from __future__ import annotations

import os
from pathlib import Path


def _cmd_sweep(args) -> int:
    from fleet.errors import ConfigError
    from fleet.sweep import engine
    from fleet.sweep.spec import load_sweep

    spec, points = load_sweep(args.sweep)
    if args.workers is not None and args.workers < 1:
        raise ConfigError("--workers: at least 1")
    out = Path(args.out or Path("sweeps") / spec.name).absolute()  # printed: say where, wherever the user is
    workers = args.workers or (args.parallel if args.networked else max(1, os.cpu_count() or 1))
    where = ("this process" if args.in_process else args.scheduler or f"a local Dask cluster of {workers} processes")
    print(f"{spec.name}: {len(points)} runs with {'fleet run (lockstep)' if args.networked else 'fleet sim'} "
          f"on {where}; rows in {out}/")
    report = engine.run(spec, points, out, scheduler=args.scheduler, workers=workers, networked=args.networked,
                        in_process=args.in_process, limit=args.limit, quiet=args.quiet)
    print(f"ran {report['ran']}, skipped {report['skipped']} already done, in {report['wall_s']:.1f} s; "
          f"{report.get('passed', 0)} of {report['rows']} passed, {report.get('errors', 0)} errors")
    for f in report["files"]:
        print(f"wrote      {f}")
    if "note" in report:
        print(report["note"])
    return 0 if not report.get("errors") else 1


def add_commands(sub) -> None:
    s = sub.add_parser("sweep", help="run a grid of experiments (fleet sim, or fleet run --networked) on Dask",
                       description="Run every point of a sweep's grid; one row a run in rows.csv and "
                                   "rows.parquet, success and settling maps, the polygon outcomes. A rerun with "
                                   "the same --out runs only what is missing.")
    s.add_argument("sweep", metavar="SWEEP.yaml", help="the sweep: base experiment, axes, heatmaps")
    s.add_argument("--out", help="output folder (default sweeps/<name>)")
    s.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="a running Dask scheduler (default: a local "
                                                                  "cluster of processes)")
    s.add_argument("--workers", type=int, help="local cluster: worker processes (default: the cores; "
                                               "--networked: --parallel)")
    s.add_argument("--networked", action="store_true", help="run each point with fleet run in lockstep (router, "
                                                            "tracker, an agent process per robot)")
    s.add_argument("--parallel", type=int, default=2, help="--networked: runs at once (default 2)")
    s.add_argument("--in-process", action="store_true", help="no cluster: run every chunk in this process")
    s.add_argument("--limit", type=int, help="run at most this many of the missing points (then stop)")
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    s.set_defaults(func=_cmd_sweep)
