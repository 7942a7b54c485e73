"""The fleet router: a Zenoh router in a Python process, with per-run credentials and ACL.

``fleet router CONFIG.yaml --run RUN --secrets DIR [--tls]`` generates the run's identities in
DIR when it is absent (usrpwd credentials, or with --tls a CA and one certificate bundle per
process), uses them when DIR is private to it and refuses it otherwise, derives the access
control from the graph (subjects by username, or by certificate common name), listens,
prints ``READY <locators as JSON>`` on stdout and serves until SIGINT/SIGTERM.

A mesh, for runs larger than one router takes (~350 client sessions here, docs/benchmarks.md):
``--relay K --upstream ENDPOINT`` makes the router relay K of the run. It dials the main router
(as user relay-K), enforces the same ACL and caps on the robots that connect to it, and
accepts the main router's traffic by its zenoh id. The ids are random per run, in the secrets
folder (mesh.json) with the credentials.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import zenoh

from fleet.wire import acl, certs, transport
from fleet.config import Experiment, resolve
from fleet.errors import StartupError
from fleet.wire.lifecycle import stop_event


def run_users(exp: Experiment, relays: int = 0) -> list[str]:
    return ([acl.SUPERVISOR, acl.TRACKER] + [acl.robot_user(r) for r in exp.robots.id_list()]
            + [acl.relay_user(k) for k in range(relays)])


WILDCARDS = ("0.0.0.0", "::", "[::]", "")
TLS_SCHEMES = ("tls/", "quic/")  # both carry mutual TLS (QUIC: TLS 1.3 over UDP, no TCP head-of-line stall)


def endpoint_host(endpoint: str) -> str:
    """The host of tcp/HOST:PORT or tls/[V6]:PORT."""
    addr = endpoint.split("/", 1)[-1].split("#", 1)[0]
    host = addr.rsplit(":", 1)[0]
    return host[1:-1] if host.startswith("[") and host.endswith("]") else host


def make_secrets(exp: Experiment, folder: Path, tls: bool = False, hosts=(), relays: int = 0) -> Path:
    """Fresh identities of every user of the run in a new private folder (refused if it exists):
    usrpwd credentials, or with tls a per-run CA and one bundle per process (the router's
    certificate names hosts), and with relays the mesh's zenoh ids. Returns the folder."""
    folder = Path(folder)
    if tls:
        acl.make_private_dir(folder)
        certs.write_bundles(folder, exp.name, run_users(exp, relays), [h for h in hosts if h not in WILDCARDS])
    else:
        acl.write_run_secrets(folder, acl.make_credentials(run_users(exp, relays)))
    if relays:
        acl.write_secret(folder / acl.MESH, json.dumps(acl.make_mesh(relays)))
    return folder


def read_mesh(folder: Path) -> dict | None:
    path = Path(folder) / acl.MESH
    return json.loads(path.read_text()) if path.is_file() else None


def ensure_secrets(exp: Experiment, folder: Path, tls: bool = False, hosts=()) -> Path:
    """The run's identities in folder: made fresh if the folder is absent or empty, used only
    if it is private to us (0700 folder, 0600 files, ours): a planted folder is refused."""
    folder = Path(folder)
    if not folder.exists() or (folder.is_dir() and not any(folder.iterdir())):
        if folder.exists():
            folder.rmdir()
        return make_secrets(exp, folder, tls, hosts)
    acl.check_private(folder)
    needed = folder / "router" / certs.KEY if tls else folder / acl.DICTIONARY
    if not needed.is_file():
        raise StartupError(f"{folder}: holds no {needed.relative_to(folder)}: not a run's "
                           f"{'TLS' if tls else 'usrpwd'} secrets folder")
    return folder


def neighbours_of(exp: Experiment) -> dict[str, list[str]]:
    ids = exp.robots.id_list()
    g = exp.graph()
    return {rid: [ids[j] for j in g.neighbours(k)] for k, rid in enumerate(ids)}


def build_config(exp: Experiment, run: str, listen, secrets: Path | None, open_mode: bool, config_file=None,
                 tls: bool = False, relay: int | None = None, upstream: str | None = None):
    """The router's zenoh config; with relay K (and the main router's endpoint) relay K's."""
    if relay is not None and (open_mode or upstream is None):
        raise StartupError("a relay needs the run's secrets and --upstream (the main router's endpoint)")
    if open_mode:
        cfg = transport.router_config(listen, config_file=config_file)
    else:
        if tls and any(not ep.startswith(TLS_SCHEMES) for ep in listen or []):
            raise StartupError(f"--tls: every listen endpoint must be tls/HOST:PORT or quic/HOST:PORT (got {listen})")
        folder = ensure_secrets(exp, secrets, tls, [endpoint_host(ep) for ep in listen or []])
        ids = exp.robots.id_list()
        mesh = read_mesh(folder)
        if relay is not None and (mesh is None or not 0 <= relay < len(mesh["relays"])):
            raise StartupError(f"{folder}: no relay {relay} in this run's mesh")
        carriers = [] if mesh is None or relay is not None else [
            (acl.relay_user(k), zid) for k, zid in enumerate(mesh["relays"])]
        rules = acl.acl_config(run, ids, neighbours_of(exp), "cert_common_names" if tls else "usernames",
                               exp.transport(), relays=carriers, upstream=None if relay is None else mesh["router"])
        me = "router" if relay is None else acl.relay_user(relay)
        cfg = transport.router_config(listen, None if tls else str(folder / acl.DICTIONARY), rules,
                                      config_file=config_file, low_pass_filter=acl.payload_limits(run),
                                      downsampling=acl.rate_limits(run, ids),
                                      tls=certs.Bundle(folder / me) if tls else None)
        if mesh is not None:
            cfg.insert_json5("id", json.dumps(mesh["router"] if relay is None else mesh["relays"][relay]))
        if relay is not None:
            transport.dial_upstream(cfg, upstream, certs.Bundle(folder / me) if tls else
                                    acl.read_credentials(folder / f"{me}.cred.json"), str(folder / acl.DICTIONARY))
    # read access to our own admin space, to report the bound locators (port 0)
    cfg.insert_json5("adminspace", json.dumps({"enabled": True, "permissions": {"read": True, "write": False}}))
    return cfg


def locators(session: zenoh.Session) -> list[str]:
    for reply in session.get(f"@/{session.zid()}/router", timeout=5.0):
        if reply.ok is not None:
            return list(json.loads(reply.ok.payload.to_bytes()).get("locators", []))
    raise StartupError("the router did not report its locators")


def serve(exp: Experiment, run: str, listen, secrets, open_mode: bool, ready_file=None, config_file=None,
          tls: bool = False, relay: int | None = None, upstream: str | None = None) -> int:
    exp = resolve(exp)
    if open_mode:
        print("fleet router: WARNING: --open: NO ACCESS CONTROL, NO AUTHENTICATION; every client sees "
              "everything (development only)", file=sys.stderr, flush=True)
    stop = stop_event()
    cfg = build_config(exp, run, listen, Path(secrets) if secrets else None, open_mode, config_file, tls, relay,
                       upstream)
    if relay is None:  # a relay dials the main router: it keeps zenoh's wait for its links
        transport.start_at_once(cfg)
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
