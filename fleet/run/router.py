"""The fleet router: a Zenoh router in a Python process, with per-run credentials and ACL.

``fleet router CONFIG.yaml --run RUN --secrets DIR`` generates (or reuses) the run's usrpwd
dictionary and credentials files in DIR, derives the access control from the graph, listens,
prints ``READY <locators as JSON>`` on stdout and serves until SIGINT/SIGTERM.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import zenoh

from fleet.wire import acl, transport
from fleet.config import Experiment, resolve
from fleet.errors import StartupError
from fleet.wire.lifecycle import stop_event


def run_users(exp: Experiment) -> list[str]:
    return [acl.SUPERVISOR, acl.TRACKER] + [acl.robot_user(r) for r in exp.robots.id_list()]


def make_secrets(exp: Experiment, folder: Path) -> Path:
    """Fresh credentials of every user of the run in a new private folder (refused if it exists)."""
    acl.write_run_secrets(folder, acl.make_credentials(run_users(exp)))
    return Path(folder) / acl.DICTIONARY


def ensure_secrets(exp: Experiment, folder: Path) -> Path:
    """The usrpwd dictionary in folder: made fresh if the folder is absent or empty, used only
    if it is private to us (0700 folder, 0600 files, ours): a planted folder is refused."""
    folder = Path(folder)
    if not folder.exists() or (folder.is_dir() and not any(folder.iterdir())):
        if folder.exists():
            folder.rmdir()
        return make_secrets(exp, folder)
    acl.check_private(folder)
    dictionary = folder / acl.DICTIONARY
    if not dictionary.is_file():
        raise StartupError(f"{folder}: holds no {acl.DICTIONARY}: not a run's secrets folder")
    return dictionary


def neighbours_of(exp: Experiment) -> dict[str, list[str]]:
    ids = exp.robots.id_list()
    g = exp.graph()
    return {rid: [ids[j] for j in g.neighbours(k)] for k, rid in enumerate(ids)}


def build_config(exp: Experiment, run: str, listen, secrets: Path | None, open_mode: bool, config_file=None):
    if open_mode:
        cfg = transport.router_config(listen, config_file=config_file)
    else:
        dictionary = ensure_secrets(exp, secrets)
        ids = exp.robots.id_list()
        cfg = transport.router_config(listen, str(dictionary), acl.acl_config(run, ids, neighbours_of(exp)),
                                      config_file=config_file, low_pass_filter=acl.payload_limits(run, ids),
                                      downsampling=acl.rate_limits(run, ids))
    # read access to our own admin space, to report the bound locators (port 0)
    cfg.insert_json5("adminspace", json.dumps({"enabled": True, "permissions": {"read": True, "write": False}}))
    return cfg


def locators(session: zenoh.Session) -> list[str]:
    for reply in session.get(f"@/{session.zid()}/router", timeout=5.0):
        if reply.ok is not None:
            return list(json.loads(reply.ok.payload.to_bytes()).get("locators", []))
    raise StartupError("the router did not report its locators")


def serve(exp: Experiment, run: str, listen, secrets, open_mode: bool, ready_file=None, config_file=None) -> int:
    exp = resolve(exp)
    if open_mode:
        print("fleet router: WARNING: --open: NO ACCESS CONTROL, NO AUTHENTICATION; every client sees "
              "everything (development only)", file=sys.stderr, flush=True)
    stop = stop_event()
    cfg = build_config(exp, run, listen, Path(secrets) if secrets else None, open_mode, config_file)
    try:
        session = zenoh.open(cfg)
    except zenoh.ZError as exc:
        raise StartupError(f"router cannot listen on {listen}: {exc}") from None
    try:
        locs = locators(session)
        line = json.dumps(locs)
        if ready_file:
            Path(ready_file).write_text(line)
        print(f"READY {line}", flush=True)
        stop.wait()
    finally:
        session.close()
    return 0
