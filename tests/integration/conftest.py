"""Real processes on loopback: a fleet router on a unix socket per test, real clients."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time
import uuid
from pathlib import Path

import pytest
import yaml
import zenoh

from fleet.wire import acl, keys, transport
from fleet.run.children import Child, LineReader, python_argv, spawn, stop_all
from tests.waiting import poll

pytestmark = pytest.mark.integration
ROOT = Path(__file__).resolve().parents[2]


def unix_endpoint() -> str:
    """A unix-socket endpoint: no port races between tests; short, for the 108-byte limit."""
    return f"unixsock-stream//tmp/fleet-{uuid.uuid4().hex[:12]}.sock"


def remove_socket(endpoint: str) -> None:
    """A unix socket's file and lock, once nothing listens on it: zenoh removes them on a clean
    close, a router the test killed leaves them in /tmp."""
    path = endpoint.removeprefix("unixsock-stream/")
    for p in (path, path + ".lock"):
        Path(p).unlink(missing_ok=True)


def write_config(folder: Path, data: dict) -> Path:
    p = folder / f"{data['name']}.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


def small_experiment(name="it", **over) -> dict:
    d = {
        "name": name, "seed": 3, "duration_s": 30.0,
        # point robots: these runs test the network, the trust and the clocks (test_bodies.py
        # and the paper configs have bodies)
        "robots": {"count": 5, "radius": 0.0, "random": {"area": [-1, 1, -1, 1], "min_separation": 0.3}},
        "topology": "ring",
        "law": {"name": "circular-vision", "kappa": 0.05, "omega0": 0.2},
        "criterion": {"kind": "none"},
        "clock": {"mode": "realtime", "time_scale": 1.0},
    }
    d.update(over)
    return d


class Stack:
    """A router (with ACL) and helpers to start nodes and open clients as any user."""

    def __init__(self, folder: Path, config: Path, run: str):
        self.folder = folder
        self.config = config
        self.run = run
        self.secrets = folder / "secrets"
        self.endpoint = unix_endpoint()
        self.children: list[Child] = []
        self.sessions: list[zenoh.Session] = []
        self._flush_answer = None  # the queryable answering the tracker's flush, once one is started

    def spawn_router(self, name: str, endpoint: str, *extra: str) -> tuple[Child, list[str]]:
        child = spawn(name, python_argv("fleet", "router", str(self.config), "--run", self.run, "--secrets",
                                        str(self.secrets), "--listen", endpoint, *extra), self.folder, stdout_pipe=True)
        self.children.append(child)
        line = LineReader(child).wait_for("READY", 20)
        assert line, child.tail()
        return child, json.loads(line[len("READY "):])

    def start_router(self):
        child, self.locators = self.spawn_router("router", self.endpoint)
        return child

    def cred(self, user: str) -> Path:
        return self.secrets / f"{user}.cred.json"

    def start(self, name: str, module: str, *args: str) -> Child:
        child = spawn(name, python_argv(module, *args), self.folder)
        self.children.append(child)
        return child

    def start_tracker(self, *extra: str) -> Child:
        if self._flush_answer is None:
            self._answer_flush()
        return self.start("tracker", "tracker_sim", "--run", self.run, "--config", str(self.config), "--credentials",
                          str(self.cred(acl.TRACKER)), "--connect", self.endpoint, *extra)

    def _answer_flush(self) -> None:
        """The supervisor's part the tracker's last act needs: its flush (a query on its config
        key, answered once its last puts have reached the router); unanswered, each stop waits
        out the flush's deadline."""
        from fleet.config import resolve
        from fleet.config_io import load_experiment

        key = keys.tracker_config(self.run)
        answer = resolve(load_experiment(self.config)).model_dump_json().encode()  # as the supervisor's
        # held: a dropped queryable is undeclared
        self._flush_answer = self.open("supervisor").declare_queryable(key, lambda q: q.reply(key, answer),
                                                                       complete=True)

    def open(self, user: str | None, password: str | None = None, timeout_ms: int = 10000) -> zenoh.Session:
        creds = None
        if user is not None:
            creds = acl.read_credentials(self.cred(user)) if password is None else acl.Credentials(user, password)
        s = zenoh.open(transport.client_config([self.endpoint_of(user)], creds, timeout_ms=timeout_ms))
        self.sessions.append(s)
        return s

    def endpoint_of(self, user: str | None) -> str:
        return self.endpoint

    def close(self):
        # the tracker first, while the routers and the answer to its flush are there
        stop_all([c for c in self.children if c.name == "tracker"], grace_s=5.0)
        for s in self.sessions:
            s.close()
        stop_all(self.children, grace_s=5.0)
        for ep in (self.endpoint, getattr(self, "relay_endpoint", None)):
            if ep is not None:
                remove_socket(ep)

    def logs(self) -> str:
        return "\n".join(f"--- {c.name} (rc={c.proc.returncode})\n{c.tail(30)}" for c in self.children)


class MeshStack(Stack):
    """The same, with a relay router (fleet router --relay 0) between the robots and the main
    router: robots dial the relay, the tracker and supervisor the main router."""

    def start_router(self):
        from fleet.config_io import load_experiment
        from fleet.run.router import make_secrets

        make_secrets(load_experiment(self.config), self.secrets, relays=1)
        child = super().start_router()
        self.relay_endpoint = unix_endpoint()
        self.spawn_router("relay", self.relay_endpoint, "--relay", "0", "--upstream", self.endpoint)
        return child

    def endpoint_of(self, user: str | None) -> str:
        return self.relay_endpoint if user is None or user.startswith("robot-") else self.endpoint


class Collector:
    """Thread-safe list of (key, payload) with a condition to wait on."""

    def __init__(self):
        self.items: list[tuple[str, bytes]] = []
        self.cond = threading.Condition()

    def __call__(self, sample):
        with self.cond:
            self.items.append((str(sample.key_expr), sample.payload.to_bytes()))
            self.cond.notify_all()

    def wait(self, pred, timeout_s: float) -> bool:
        end = time.monotonic() + timeout_s
        with self.cond:
            while not pred(self.items):
                left = end - time.monotonic()
                if left <= 0:
                    return False
                self.cond.wait(left)
            return True

    def keys(self) -> set[str]:
        with self.cond:
            return {k for k, _ in self.items}


@pytest.fixture
def session():
    """A peer session of its own on loopback, for a node driven in this process (no router)."""
    conf = zenoh.Config()
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("listen/endpoints", '["tcp/127.0.0.1:0"]')
    with zenoh.open(conf) as s:
        yield s


@pytest.fixture
def stack(tmp_path, request):
    cfg = write_config(tmp_path, small_experiment())
    s = (MeshStack if getattr(request, "param", None) == "relay" else Stack)(tmp_path, cfg, "it")
    s.start_router()
    yield s
    failed = getattr(request.node, "rep_call", None)
    s.close()
    if failed is not None and failed.failed:
        print(s.logs())


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    rep = outcome.get_result()
    setattr(item, "rep_" + rep.when, rep)


def fleet_run(args, timeout=300, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "fleet", "run", *args], capture_output=True, text=True,
                          timeout=timeout, cwd=kw.pop("cwd", ROOT), **kw)


def pids_alive(pids) -> list[int]:
    alive = []
    for pid in pids:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            continue
        # a zombie is not a live process
        try:
            with open(f"/proc/{pid}/stat") as f:
                if f.read().split(")")[-1].split()[0] == "Z":
                    continue
        except OSError:
            continue
        alive.append(pid)
    return alive


def wait_gone(pids, timeout_s: float) -> list[int]:
    """The pids still alive after up to timeout_s (polled: a process table has no event)."""
    poll(lambda: not pids_alive(pids), timeout_s)
    return pids_alive(pids)

