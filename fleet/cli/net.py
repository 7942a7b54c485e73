"""Sub-commands that talk over Zenoh: router, tracker, agent, run (and recording tools)."""

from __future__ import annotations

import json

from fleet.cli.args import add_zenoh_arguments
from fleet.errors import ConfigError, StartupError
from fleet.wire import keys


def _cmd_router(args) -> int:
    from fleet.config_io import load_experiment
    from fleet.run.router import serve

    if args.run is not None:
        keys.check_id(args.run, "run id")
    exp = load_experiment(args.config)
    if not args.open and not args.secrets:
        raise ConfigError("fleet router: give --secrets DIR (credentials) or --open (no access control)")
    listen = args.listen or [("tls" if args.tls else "tcp") + "/127.0.0.1:7447"]
    if (args.relay is None) != (args.upstream is None):
        raise ConfigError("fleet router: --relay K and --upstream ENDPOINT go together")
    return serve(exp, args.run or exp.name, listen, args.secrets, args.open, args.ready_file, args.zenoh_config,
                 args.tls, args.relay, args.upstream)


def _load_tracker_experiment(args, session, stop):
    from fleet.config_io import load_experiment, parse_experiment
    from fleet.wire.transport import fetch
    
    if args.config:
        return load_experiment(args.config)
    data = fetch(session, keys.tracker_config(args.run), args.config_timeout, stop)
    if data is None:
        raise StartupError(f"no config for the tracker of run {args.run!r} within {args.config_timeout:g} s "
                           f"(is the supervisor up?)")
    return parse_experiment(json.loads(data), f"config of run {args.run}")


def _cmd_tracker(args) -> int:
    from fleet.wire.lifecycle import stop_event
    from fleet.wire.transport import open_client
    from tracker_sim.node import TrackerNode

    if args.run is not None:
        keys.check_id(args.run, "run id")
    stop = stop_event()
    session = open_client(args, args.credentials)
    try:
        exp = _load_tracker_experiment(args, session, stop)
        run = args.run or exp.name
        node = TrackerNode(session, exp, run, stop, args.wait_agents)
        try:
            counts = node.run()
        finally:
            node.close()
        print(json.dumps(counts), flush=True)
    finally:
        session.close()
    return 0


def _cmd_agent(args) -> int:
    from agents.main import main as agent_main

    return agent_main(args)


def add_agent_arguments(s) -> None:
    s.add_argument("--run", required=True, help="run id (the fleet/<run>/ prefix)")
    s.add_argument("--id", required=True, help="this robot's id")
    s.add_argument("--credentials", help="robot-<id>'s identity: a credentials file (usrpwd JSON) or a TLS "
                                        "bundle folder (key.pem, cert.pem, ca.pem), mode 0600")
    s.add_argument("--config-timeout", type=float, default=20.0, help="wait this long for the config [s]")
    add_zenoh_arguments(s)


def add_commands(sub) -> None:
    s = sub.add_parser("router", help="the fleet router (Zenoh router with per-run ACL)")
    s.add_argument("config", metavar="CONFIG.yaml", help="the experiment (its graph gives the ACL)")
    s.add_argument("--run", help="run id (default: the experiment name)")
    s.add_argument("--secrets", help="folder for the usrpwd dictionary and credentials files")
    s.add_argument("--open", action="store_true", help="no access control, no authentication (development only)")
    s.add_argument("--ready-file", help="write the bound locators (JSON) here once listening")
    s.add_argument("--tls", action="store_true",
                   help="mutual TLS: listen on tls/ endpoints, ACL subjects by certificate common name")
    s.add_argument("--relay", type=int, metavar="K", help="be relay K of the run's mesh (fleet run --relays)")
    s.add_argument("--upstream", metavar="ENDPOINT", help="with --relay: the main router's endpoint")
    add_zenoh_arguments(s)
    s.set_defaults(func=_cmd_router)

    s = sub.add_parser("tracker", help="the tracker emulator (plant, camera, odometry, EKF)")
    s.add_argument("--run", help="run id (default: the experiment name, with --config)")
    s.add_argument("--config", help="experiment YAML; without it the config is fetched from the supervisor")
    s.add_argument("--credentials", help="the tracker's identity: credentials file or TLS bundle folder")
    s.add_argument("--wait-agents", type=float, default=30.0, help="wait this long for every agent token [s]")
    s.add_argument("--config-timeout", type=float, default=20.0, help="wait this long for the config [s]")
    add_zenoh_arguments(s)
    s.set_defaults(func=_cmd_tracker)

    s = sub.add_parser("agent", help="one robot's agent process")
    add_agent_arguments(s)
    s.set_defaults(func=_cmd_agent)

    from fleet.cli import run as cli_run

    cli_run.add_commands(sub)

    from fleet.cli.doctor import add_command as add_doctor
    from fleet.cli.testworld import add_command as add_testworld

    add_testworld(sub)
    add_doctor(sub)

