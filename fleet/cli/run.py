"""fleet run / analyze / recover."""

from __future__ import annotations

import sys
from pathlib import Path

from fleet.cli.args import add_live_argument, add_set_argument, add_zenoh_arguments, live_address
from fleet.errors import ConfigError


def _cmd_run(args) -> int:
    from fleet.config_io import check_runnable, load_experiment, with_overrides
    from fleet.run.supervisor import RunOptions, Supervisor

    exp = load_experiment(args.config, sets=args.set or ())
    check_runnable(exp, args.config)
    if args.duration is not None:
        exp = with_overrides(exp, "--duration", duration_s=args.duration)
    across_hosts = args.deploy == "lan" or bool(args.external)
    if args.tls and args.insecure:
        raise ConfigError("--tls and --insecure contradict each other")
    tls = args.tls or (across_hosts and not args.insecure)
    if args.insecure and across_hosts:
        print("fleet run: WARNING: --insecure: plain TCP across hosts; every key, pose and command can be read "
              "(and the link tampered with) on the network; usrpwd only authenticates", file=sys.stderr, flush=True)
    opts = RunOptions(out=Path(args.out) if args.out else None, listen=args.listen, advertise=args.advertise,
                      deploy=args.deploy, external=set(args.external or []),
                      startup_timeout_s=args.startup_timeout, grace_s=args.grace, quiet=args.quiet,
                      zenoh_config=args.zenoh_config, router_restarts=args.router_restarts, tls=tls,
                      fork_agents=not args.no_fork_server, relays=args.relays,
                      live=live_address(args.live))
    code = Supervisor(exp, Path(args.config).read_bytes(), opts).execute()
    return code


def _cmd_analyze(args) -> int:
    from fleet.analysis.plots import compare, plot
    from fleet.analysis.report import analyze, load
    from fleet.cli.output import show_summary
    from fleet.run.verdict import verdict_lines

    if args.compare:
        a, b = args.compare
        out = compare(a, b, args.plots or Path(a).parent)
        print(f"wrote {out}")
        return 0
    if args.recording is None:
        raise ConfigError("fleet analyze: give a recording (fleet analyze RUN.mcap) or two to --compare")
    run = load(args.recording)  # read once, for the summary and the plots
    summary = analyze(args.recording, run)
    if not args.json:  # the summary first; then the plots, each said as it is written
        show_summary(summary, False, f"{args.recording}: {len(summary['robots'])} robots, "
                     f"{summary['samples']} truth samples, {summary['t_end']:.1f} s", verdict_lines(summary))
    if not args.no_plots:
        say = None if args.json else (lambda text: print(text, flush=True))
        summary["plots"] = [str(p.absolute()) for p in plot(
            args.recording, args.plots or Path(args.recording).parent, name=args.name, at=args.at,
            trail_s=args.trail, with_animation=args.animate, progress=say, run=run)]
    if args.json:
        show_summary(summary, True, "")
    return 0 if summary["passed"] else 1


def _times(text: str) -> list[float]:
    import argparse
    import math

    try:
        out = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: times in seconds separated by commas, e.g. 0,2,11,25") from None
    if not out or any(not math.isfinite(t) or t < 0 for t in out):
        raise argparse.ArgumentTypeError(f"{text!r}: one or more finite times >= 0 [s]")
    return out


def _cmd_recover(args) -> int:
    from fleet.analysis.reading import recover

    src = Path(args.file)
    dst = Path(args.out) if args.out else src.with_name(src.name.removesuffix(".part").removesuffix(".mcap") + ".recovered.mcap")
    counts = recover(src, dst)
    if counts["messages"] == 0:
        dst.unlink(missing_ok=True)
        print(f"fleet: error: {src}: no message intact to recover ({counts['metadata']} metadata records); "
              f"nothing written", file=sys.stderr)
        return 1
    print(f"recovered {counts['messages']} messages on {counts['channels']} channels "
          f"({counts['metadata']} metadata, {counts['attachments']} attachments) -> {dst}")
    return 0


def _cmd_reproduce(args) -> int:
    from fleet.analysis.reproduce import reproduce

    from datetime import datetime, timezone

    # a new folder by default: the committed docs/paper/ changes only when asked (--out docs/paper)
    stamp = datetime.now(timezone.utc).strftime("%Y%m%d-%H%M%S")
    configs, out = Path(args.configs or "configs/paper"), Path(args.out or f"reproduce-{stamp}")
    if args.configs is None and not configs.is_dir():  # outside the clone: the clone's own
        configs = Path(__file__).resolve().parents[2] / "configs" / "paper"
    if not configs.is_dir():
        raise ConfigError(f"--configs {configs}: not a folder of experiments (the clone's configs/paper)")
    print(reproduce(configs.absolute(), out.absolute(), animate=args.animate))
    return 0


def add_commands(sub) -> None:
    s = sub.add_parser("reproduce", help="run every paper experiment with fleet sim and fleet run; table + plots")
    s.add_argument("--configs", help="folder of the paper's experiments (default configs/paper here, else the "
                                     "clone's)")
    s.add_argument("--out", help="folder for the table and the plots (default a new reproduce-<stamp>/ here; "
                                 "--out docs/paper refreshes the committed copy)")
    s.add_argument("--animate", action="store_true", help="also write each fleet run as a video")
    s.set_defaults(func=_cmd_reproduce)

    s = sub.add_parser("run", help="run an experiment over real processes and Zenoh, recorded to MCAP")
    s.add_argument("config", metavar="CONFIG.yaml", help="the experiment")
    s.add_argument("--out", help="run folder, new or empty (default runs/<name>-<stamp>)")
    s.add_argument("--duration", type=float, help="override duration_s [s]")
    add_set_argument(s)
    s.add_argument("--deploy", choices=["local", "lan"], default="local",
                   help="lan: start only router, recorder and config service here; print the other hosts' commands")
    s.add_argument("--advertise", help="lan: the endpoint other hosts connect to, e.g. tcp/192.0.2.10:7447")
    s.add_argument("--external", action="append", metavar="ID",
                   help="do not start this robot's agent (or 'tracker'): it runs on another host")
    s.add_argument("--startup-timeout", type=float, default=None,
                   help="deadline for every process to come up [s] (default 30, and 0.2 more a robot beyond 50)")
    s.add_argument("--grace", type=float, default=5.0, help="SIGINT to SIGKILL grace period [s]")
    s.add_argument("--tls", action="store_true",
                   help="mutual TLS even on loopback (the default across hosts: --deploy lan, --external)")
    s.add_argument("--insecure", action="store_true",
                   help="across hosts, plain TCP with usrpwd instead of mutual TLS (says so loudly)")
    s.add_argument("--router-restarts", type=int, default=3, metavar="N",
                   help="restart a router that dies on the same endpoint up to N times (0: a dead router ends the run)")
    s.add_argument("--no-fork-server", action="store_true",
                   help="start each agent, the tracker, the routers and the recorder as a fresh interpreter "
                        "(slower) instead of forking them from a warm fork server")
    s.add_argument("--relays", type=int, default=None, metavar="K",
                   help="relay routers for this host's agents, a mesh behind the main router (default: none up to "
                        "250 local agents, then one per 200; one router takes ~350 sessions)")
    s.add_argument("--quiet", action="store_true", help="print nothing but errors")
    add_live_argument(s)
    add_zenoh_arguments(s)
    s.set_defaults(func=_cmd_run)

    s = sub.add_parser("analyze", help="metrics and plots from a recording")
    s.add_argument("recording", nargs="?", metavar="RUN.mcap", help="a recording of fleet run or fleet sim")
    s.add_argument("--json", action="store_true", help="print the summary as JSON")
    s.add_argument("--plots", help="folder for the PNG plots (default: beside the recording)")
    s.add_argument("--no-plots", action="store_true", help="metrics only")
    s.add_argument("--at", type=_times, metavar="T1,T2,...",
                   help="moments of the snapshot panels [s] (default: the experiment's plots.at, else four "
                        "spread over the run), e.g. --at 0,2,11,25 for the paper's Fig. 8")
    s.add_argument("--trail", type=float, metavar="S", help="draw only the last S seconds of each path "
                                                            "(default: the whole path)")
    s.add_argument("--animate", action="store_true",
                   help="also write the run as a video (MP4 when ffmpeg is installed, else GIF)")
    s.add_argument("--name", help="plot file names start with this (default: the run id)")
    s.add_argument("--compare", nargs=2, metavar=("A.mcap", "B.mcap"), help="overlay two runs")
    s.set_defaults(func=_cmd_analyze)

    s = sub.add_parser("recover", help="make a valid, indexed MCAP from a file cut short by a kill")
    s.add_argument("file", metavar="FILE.mcap[.part]", help="a recording cut short by a kill")
    s.add_argument("--out", help="the recovered file (default FILE.recovered.mcap)")
    s.set_defaults(func=_cmd_recover)
