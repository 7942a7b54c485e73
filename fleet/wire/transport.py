"""The one place that builds Zenoh configs (client and router) and opens sessions.

Clients: explicit connect endpoints, connect timeout with retry, a short lease, timestamping,
multicast scouting off. Routers: listen endpoints, optional usrpwd and access control.
Identity is either usrpwd credentials (loopback) or a TLS bundle (mutual TLS across hosts:
the ACL subject is the certificate's common name).
See ../shared/ZENOH.md for the measured facts behind each setting.
"""

from __future__ import annotations

import json
import threading
import time

import zenoh

from fleet.errors import StartupError
from fleet.wire.acl import Credentials, read_credentials
from fleet.wire.certs import Bundle

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
LEASE_MS = 3000


def _base(mode: str, config_file: str | None) -> zenoh.Config:
    cfg = zenoh.Config.from_file(config_file) if config_file else zenoh.Config()
    cfg.insert_json5("mode", json.dumps(mode))
    cfg.insert_json5("scouting/multicast/enabled", "false")
    cfg.insert_json5("timestamping/enabled", json.dumps({"router": True, "peer": True, "client": True}))
    cfg.insert_json5("transport/link/tx/lease", str(LEASE_MS))
    key = "transport/link/tx/queue/congestion_control/block/wait_before_close"
    if json.loads(cfg.get_json(key)) == ZENOH_BLOCK_CLOSE_US:  # unless the user's file says otherwise
        cfg.insert_json5(key, str(BLOCK_CLOSE_US))
    return cfg


# How long a put that must arrive (CongestionControl.BLOCK: poses, commands, the recording)
# may wait for a slow link before zenoh closes that link. Zenoh's 5 s closed the recorder's
# link of a run that had fallen behind (its CPU starved by 50 agents) and the samples queued
# for it were lost: holes in the middle of a recording (docs/benchmarks.md). A dead peer is
# found by its lease (LEASE_MS) long before this; a live but slow one now holds its senders
# back (the run then says "not real time") instead of losing data.
ZENOH_BLOCK_CLOSE_US = 5_000_000
BLOCK_CLOSE_US = 60_000_000


# dialling a router. Short and nearly flat on purpose: with the router's half-open links at
# their cap (accept_pending) it refuses a new link at once; on the old schedule (100 ms
# doubling to 1 s) a client got in ~4.8 s after a slot freed, every time; on this one about
# half the time 0.3 s after (docs/benchmarks.md, "Half-open links")
CONNECT_RETRY = {"period_init_ms": 50, "period_max_ms": 200, "period_increase_factor": 1.5}
# a client's deadline to reach its router: at the half-open cap one waits about the router's
# accept timeout (3 s), or 4.3 s more about half the time: twice that worst case
CONNECT_TIMEOUT_MS = 15_000


def client_config(connect=None, credentials: Credentials | None = None, config_file: str | None = None,
                  timeout_ms: int = CONNECT_TIMEOUT_MS, listen=None) -> zenoh.Config:
    """A client of the fleet router."""
    cfg = _base("client", config_file)
    endpoints = list(connect or [DEFAULT_ENDPOINT])
    cfg.insert_json5("connect/endpoints", json.dumps(endpoints))
    cfg.insert_json5("connect/timeout_ms", str(timeout_ms))
    cfg.insert_json5("connect/retry", json.dumps(CONNECT_RETRY))
    cfg.insert_json5("listen/endpoints", json.dumps(list(listen or [])))
    if isinstance(credentials, Bundle):
        cfg.insert_json5("transport/link/tls", json.dumps({
            "root_ca_certificate": str(credentials.ca), "connect_private_key": str(credentials.key),
            "connect_certificate": str(credentials.cert), "enable_mtls": True}))
    elif credentials is not None:
        cfg.insert_json5("transport/auth/usrpwd", json.dumps({"user": credentials.user, "password": credentials.password}))
    return cfg


def load_identity(path) -> Credentials | Bundle:
    """A credentials file (usrpwd JSON) or a TLS bundle folder (key.pem, cert.pem, ca.pem)."""
    from pathlib import Path

    path = Path(path)
    if path.is_dir():
        bundle = Bundle(path)
        if not bundle.exists():
            raise StartupError(f"{path}: not a TLS bundle (key.pem, cert.pem and ca.pem)")
        return bundle
    try:
        return read_credentials(path)
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise StartupError(f"{path}: unreadable credentials ({type(exc).__name__})") from None


ACCEPT_TIMEOUT_MS = 3000  # a link must finish its handshake (auth included) within this, on a loaded host too
ACCEPT_PENDING = 1000  # half-open links held at once (zenoh's default of 100 is a lock-out)


def router_config(listen=None, dictionary_file: str | None = None, acl: dict | None = None,
                  config_file: str | None = None, low_pass_filter: list | None = None,
                  downsampling: list | None = None, tls: Bundle | None = None) -> zenoh.Config:
    """The fleet router: listen endpoints, bounded half-open links, and (unless open) usrpwd,
    access control and per-key size and rate caps."""
    cfg = _base("router", config_file)
    cfg.insert_json5("listen/endpoints", json.dumps(list(listen or [DEFAULT_ENDPOINT])))
    cfg.insert_json5("connect/endpoints", "[]")
    cfg.insert_json5("scouting/gossip/enabled", "false")
    # unauthenticated sockets must not keep legitimate clients out (ZENOH.md, router defences)
    cfg.insert_json5("transport/unicast/accept_timeout", str(ACCEPT_TIMEOUT_MS))
    cfg.insert_json5("transport/unicast/accept_pending", str(ACCEPT_PENDING))
    if dictionary_file:
        cfg.insert_json5("transport/auth/usrpwd", json.dumps({"dictionary_file": str(dictionary_file)}))
    if tls is not None:  # mutual TLS: a client without a certificate of this run's CA is refused
        cfg.insert_json5("transport/link/tls", json.dumps({
            "root_ca_certificate": str(tls.ca), "listen_private_key": str(tls.key),
            "listen_certificate": str(tls.cert), "enable_mtls": True}))
    if acl is not None:
        cfg.insert_json5("access_control", json.dumps(acl))
    if low_pass_filter:
        cfg.insert_json5("low_pass_filter", json.dumps(low_pass_filter))
    if downsampling:
        cfg.insert_json5("downsampling", json.dumps(downsampling))
    return cfg


def start_at_once(cfg: zenoh.Config) -> None:
    """A router that dials nobody opens without zenoh's scouting delay (500 ms, for peers to
    answer a scout this router never sends): it was a sixth of every run's start. Unless the
    user's config file sets the delay."""
    if json.loads(cfg.get_json("scouting/delay")) is None:
        cfg.insert_json5("scouting/delay", "0")


def dial_upstream(cfg: zenoh.Config, upstream: str, identity: "Credentials | Bundle", dictionary_file: str) -> None:
    """Make a router config a relay: it dials the main router (retrying for as long as it runs,
    so a restarted main router is found again) with its own identity, and still authenticates
    its own clients (usrpwd dictionary, or the run's CA)."""
    cfg.insert_json5("connect/endpoints", json.dumps([upstream]))
    cfg.insert_json5("connect/timeout_ms", "-1")
    cfg.insert_json5("connect/retry", json.dumps(CONNECT_RETRY))
    if isinstance(identity, Bundle):
        cfg.insert_json5("transport/link/tls/connect_private_key", json.dumps(str(identity.key)))
        cfg.insert_json5("transport/link/tls/connect_certificate", json.dumps(str(identity.cert)))
    else:
        cfg.insert_json5("transport/auth/usrpwd", json.dumps({"user": identity.user, "password": identity.password,
                                                              "dictionary_file": dictionary_file}))


def open_client(args, credentials_file: str | None = None) -> zenoh.Session:
    """Open a client session from the shared CLI flags (--connect, --zenoh-config)."""
    creds = load_identity(credentials_file) if credentials_file else None
    cfg = client_config(getattr(args, "connect", None), creds, getattr(args, "zenoh_config", None),
                        listen=getattr(args, "listen", None))
    try:
        return zenoh.open(cfg)
    except zenoh.ZError as exc:
        raise StartupError(f"cannot open a Zenoh session to {getattr(args, 'connect', None) or [DEFAULT_ENDPOINT]}: {exc}") from None


def declare_keys(session: zenoh.Session, key_exprs) -> list[zenoh.KeyExpr]:
    """Declare to zenoh the exact keys a wildcard subscriber of this Zenoh session will take. A sample
    on a declared key takes that key's cached route; one on a key the session has not declared
    is matched against the session's whole table as it arrives (zenoh's Resource::get_matches:
    18-19 us a sample received into Python against 9-10 declared, docs/benchmarks.md). The
    wildcard still takes every other key; undeclare_keys when the subscriber goes."""
    return [session.declare_keyexpr(k) for k in key_exprs]


def undeclare_keys(session: zenoh.Session, declared) -> None:
    for k in declared:
        try:
            session.undeclare(k)
        except zenoh.ZError:  # the session is closing, or closed: the declaration goes with it
            pass


class TokenWatch:
    """Live liveliness tokens under a key expression, kept from a history subscriber.

    ``wait_for(keys, deadline)`` blocks on a condition variable, not on sleeps.
    """

    def __init__(self, session: zenoh.Session, key_expr: str):
        self._cond = threading.Condition()
        self.alive: set[str] = set()
        # every key seen alive, however briefly: a token that came and went between two looks
        # at alive (a lockstep tracker's whole run can fit in an agent's idle sleep) was there
        self.ever: set[str] = set()
        self.version = 0  # counts the changes of alive: a reader's cache of it is current while this is
        self._sub = session.liveliness().declare_subscriber(key_expr, self._on, history=True)

    def _on(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        with self._cond:
            if sample.kind == zenoh.SampleKind.PUT:
                self.alive.add(key)
                self.ever.add(key)
            else:
                self.alive.discard(key)
            self.version += 1
            self._cond.notify_all()

    def wait_for(self, wanted, timeout_s: float) -> set[str]:
        """Wait until every key in wanted is alive; return the missing ones (empty on success)."""
        wanted = set(wanted)
        end = time.monotonic() + timeout_s
        with self._cond:
            while not wanted <= self.alive:
                left = end - time.monotonic()
                if left <= 0:
                    break
                self._cond.wait(left)
            return wanted - self.alive

    def snapshot(self) -> set[str]:
        with self._cond:
            return set(self.alive)

    def seen(self, key: str) -> bool:
        """Whether key was ever alive since the watch began."""
        with self._cond:
            return key in self.ever

    def close(self) -> None:
        self._sub.undeclare()


_NEVER = threading.Event()


def flush(session: zenoh.Session, key: str, timeout_s: float = 2.0) -> bool:
    """Round trip to a queryable before the session closes: a session closed right after a
    burst of puts drops its last ones (a tracker's final tick and 'finished' event, an agent's
    'stopped', seen on a loaded machine). The query travels the same link behind them, so its
    reply means they have reached the router. Not stop-aware on purpose: it runs after a
    signal, and its deadline bounds it."""
    return fetch(session, key, timeout_s) is not None


def fetch(session: zenoh.Session, key: str, timeout_s: float, stop=None) -> bytes | None:
    """Get one reply for key, retrying until a deadline (the service may come up later)."""
    end = time.monotonic() + timeout_s
    wait = 0.05
    while time.monotonic() < end and not (stop is not None and stop.is_set()):
        for reply in session.get(key, timeout=min(2.0, max(0.1, end - time.monotonic()))):
            if reply.ok is not None:
                return reply.ok.payload.to_bytes()
        # no replier yet: back off (bounded by the deadline), then ask again
        (stop or _NEVER).wait(wait)
        wait = min(wait * 2, 1.0)
    return None

