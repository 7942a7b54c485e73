"""The fleet command line: fleet {validate,sim,layout,new,run,router,tracker,agent,analyze,recover,reproduce,sweep}.

Exit codes: 0 ok (and the experiment's criterion passed), 1 ran but failed, 2 bad input or
could not start. Config and startup errors print one line, never a traceback.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
import tempfile
from pathlib import Path

from fleet.cli.args import add_live_argument, add_set_argument, live_address
from fleet.cli.output import show_summary

from fleet.errors import ConfigError, FleetError, BadKeyError, RecordingError, StartupError


def _cmd_validate(args) -> int:
    """Check every file (each read and parsed once), then exit 2 if any was bad."""
    from fleet.config_io import load_experiment, load_yaml

    bad = 0
    for path in args.configs:
        try:
            data = load_yaml(path)
            if isinstance(data, dict) and "axes" in data:  # a sweep file (an experiment has no axes)
                from fleet.sweep.spec import load_sweep

                spec, points = load_sweep(path)
                print(f"{path}: ok (sweep {spec.name}: {len(points)} runs, every one a valid experiment)")
                continue
            exp = load_experiment(path, data)
        except ConfigError as exc:
            bad += 1
            for line in str(exc).splitlines():
                print(f"fleet: error: {line}", file=sys.stderr)
            continue
        print(f"{path}: ok ({exp.robots.n} robots, {exp.topology.kind}, {exp.law.label})")
    return 2 if bad else 0


def _cmd_sim(args) -> int:
    from fleet.config_io import load_experiment, with_overrides
    from fleet.analysis.recording import write_sim_result
    from fleet.sim import simulate
    from fleet.analysis.summary import deadlock_totals, evaluate, sim_law_failures

    yaml_text = None
    if str(args.config).endswith(".mcap"):  # a recording's experiment, its law from the file itself
        from fleet.analysis.replay import experiment_of
        from fleet.config_io import apply_sets, check_law, parse_experiment

        exp, yaml_text = experiment_of(args.config)
        if args.set:
            exp = parse_experiment(apply_sets(exp.model_dump(mode="json"), args.set),
                                   f"{args.config} (with --set {' '.join(args.set)})")
        if exp.law.name == "custom":
            check_law(exp)
    else:
        exp = load_experiment(args.config, sets=args.set or ())
        yaml_text = Path(args.config).read_bytes()
    if args.duration is not None:
        exp = with_overrides(exp, "--duration", duration_s=args.duration)
    result = simulate(exp)
    summary = evaluate(result.exp, result.t, result.xy, result.theta, result.contacts, result.v)
    summary["counts"] = result.counts
    if (dl := deadlock_totals([result.counts])) is not None:
        summary["deadlocks"] = dl
    live = live_address(args.live)
    if live is not None and not args.out:
        args.out = str(Path(tempfile.mkdtemp(prefix="fleet-sim-")) / f"{exp.name}.mcap")
    if args.out:
        path = write_sim_result(result, args.out, yaml_text, live=live,
                                pace=exp.clock.time_scale if live is not None else None)
        print(f"wrote {path}")
    from fleet.run.verdict import decide, verdict_lines

    summary["law_faults"] = sim_law_failures(result.counts)
    v = decide("finished", summary["criterion"], summary["formation_passed"],
               ([summary["contact_failure"]] if summary["contact_failure"] else []) + summary["law_faults"])
    show_summary(summary, args.json, f"{exp.name}: fleet sim, {exp.robots.n} robots, {exp.topology.kind}, "
                 f"{exp.law.label}{' + avoidance' if exp.avoidance.enabled else ''}"
                 f"{' + safety filter' if exp.safety.enabled else ''}, {exp.duration_s:g} s", verdict_lines(v))
    return v["exit_code"]


def _cmd_layout(args) -> int:
    from fleet.view.layout import layout_json, lichtblick_json

    text = lichtblick_json() if args.for_ == "lichtblick" else layout_json()
    if args.out:
        Path(args.out).write_text(text)
        print(f"wrote {Path(args.out).absolute()} ({'Lichtblick' if args.for_ == 'lichtblick' else 'Foxglove'}: "
              f"Layouts -> Import from file)")
    else:
        sys.stdout.write(text)
    return 0


def _cmd_new(args) -> int:
    from fleet.cli.newlaw import write

    for path in write(args.name, Path(args.dir)):
        print(f"wrote {path}")
    print(f"next: fleet sim {Path(args.dir) / (args.name + '.yaml')}, then pytest {Path(args.dir) / ('test_' + args.name + '.py')}")
    return 0


EPILOG = """exit codes:
  0    ran, and the experiment's criterion passed (or it has none)
  1    ran but failed: criterion not met, a process died, the recording misses ticks
  2    bad input or could not start: config, arguments, credentials, a folder holding a run
  130  interrupted (SIGINT)
"""


def build_parser() -> argparse.ArgumentParser:
    from fleet import __version__

    p = argparse.ArgumentParser(prog="fleet", description="Vision-based distributed formation control of unicycle "
                                "robots over Zenoh, recorded to MCAP.", epilog=EPILOG,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--version", action="version", version=f"fleet {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    s = sub.add_parser("validate", help="check experiment and sweep YAML files (nothing runs)")
    s.add_argument("configs", nargs="+", metavar="CONFIG.yaml", help="experiment files to check")
    s.set_defaults(func=_cmd_validate)

    s = sub.add_parser("sim", help="reference simulation in one process (no network)")
    s.add_argument("config", metavar="CONFIG.yaml", help="the experiment, or a recording (RUN.mcap) whose "
                                                         "experiment (and custom law) to run again")
    s.add_argument("--out", help="write the run to this MCAP file")
    s.add_argument("--duration", type=float, help="override duration_s [s]")
    add_set_argument(s)
    s.add_argument("--json", action="store_true", help="print the summary as JSON")
    add_live_argument(s, " (fleet sim then paces itself at the experiment's clock.time_scale; without "
                         "--out the file goes to a temporary folder)")
    s.set_defaults(func=_cmd_sim)

    s = sub.add_parser("layout", help="write the Foxglove layout for fleet's viewer channels")
    s.add_argument("--out", help="the layout JSON file (default: print it)")
    s.add_argument("--for", dest="for_", choices=["foxglove", "lichtblick"], default="foxglove",
                   help="the viewer: foxglove (the app's {version, content}) or lichtblick (its LayoutData: "
                        "configById, layout, globalVariables, playbackConfig)")
    s.set_defaults(func=_cmd_layout)

    s = sub.add_parser("new", help="start something of your own: fleet new law NAME")
    what = s.add_subparsers(dest="what", required=True, metavar="WHAT", help="what to start: law")
    s = what.add_parser("law", help="NAME.py (law (19) as a custom law, documented), NAME.yaml (an experiment "
                                    "that runs it) and test_NAME.py (its pytest, with fleet's plugin)")
    s.add_argument("name", metavar="NAME", help="the law's module name")
    s.add_argument("--dir", default=".", help="where to write them (default: here)")
    s.set_defaults(func=_cmd_new)

    from fleet.cli import net as cli_net
    from fleet.cli import sweep as cli_sweep

    cli_net.add_commands(sub)
    cli_sweep.add_commands(sub)
    return p


def _honour_sigint() -> None:
    """SIGINT stops a command (exit 130) however it was started. A shell script's background
    job (`fleet run x.yaml &`, a CI runner) inherits SIGINT ignored, and Python keeps it so:
    such a run or sweep then ignored `kill -INT` and ran to its end."""
    if threading.current_thread() is threading.main_thread() and signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)


def _unknown_command(parser: argparse.ArgumentParser, argv: list[str]) -> str | None:
    """'unknown command ...; did you mean ...?' for a first word that is no command (argparse
    of Python 3.11 only lists them all), or None."""
    import difflib

    first = argv[0] if argv and not argv[0].startswith("-") else None
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    if first is None or first in sub.choices:
        return None
    near = difflib.get_close_matches(first, list(sub.choices), n=1, cutoff=0.5)
    return f"unknown command {first!r}" + (f"; did you mean {near[0]!r}?" if near else "") + " (fleet --help lists them)"


def main(argv=None) -> int:
    _honour_sigint()
    parser = build_parser()
    unknown = _unknown_command(parser, list(sys.argv[1:] if argv is None else argv))
    if unknown is not None:
        print(f"fleet: error: {unknown}", file=sys.stderr)
        return 2
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (ConfigError, StartupError, RecordingError, BadKeyError) as exc:
        for line in str(exc).splitlines():  # several errors: one a line
            print(f"fleet: error: {line}", file=sys.stderr)
        return 2
    except FleetError as exc:
        print(f"fleet: error: {exc}", file=sys.stderr)
        return 1
    except OSError as exc:  # a path that cannot be read or written (--out under /proc, a full disk): bad input
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"fleet: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
