"""Mutual TLS with a per-run CA, real router and clients on loopback: the right certificate
gets in and is its ACL subject (by common name); another run's, a self-signed one or none
does not."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import zenoh

from fleet.run.children import LineReader, python_argv, spawn, stop_all
from fleet.wire import certs, keys, transport
from tests.integration.conftest import ROOT, Collector, small_experiment, write_config


@pytest.fixture
def tls_router(tmp_path):
    cfg = write_config(tmp_path, small_experiment("tlsrun", topology="ring"))
    secrets = tmp_path / "secrets"
    child = spawn("router", python_argv("fleet", "router", str(cfg), "--run", "it", "--secrets", str(secrets),
                                        "--tls", "--listen", "tls/127.0.0.1:0"), tmp_path, stdout_pipe=True)
    line = LineReader(child).wait_for("READY ", 30)
    assert line, child.tail()
    endpoint = json.loads(line[len("READY "):])[0]
    sessions: list[zenoh.Session] = []

    def open_as(bundle: certs.Bundle | None, timeout_ms: int = 3000) -> zenoh.Session:
        s = zenoh.open(transport.client_config([endpoint], bundle, timeout_ms=timeout_ms))
        sessions.append(s)
        return s

    yield secrets, endpoint, open_as
    for s in sessions:
        s.close()
    stop_all([child])


def test_bundles_are_private_and_name_their_subject(tls_router):
    secrets, _endpoint, _open = tls_router
    for subject in ("router", "supervisor", "tracker", "robot-r1"):
        b = certs.Bundle(secrets / subject)
        assert b.exists() and b.common_name() == subject
        assert b.folder.stat().st_mode & 0o077 == 0
        for f in (b.key, b.cert, b.ca):
            assert f.stat().st_mode & 0o777 == 0o600
    assert not list(secrets.rglob("*ca*.key")) and not (secrets / "ca.key").exists()  # the CA key is gone


def test_the_right_certificate_gets_in_and_is_its_acl_subject(tls_router):
    secrets, _endpoint, open_as = tls_router
    tracker = open_as(certs.Bundle(secrets / "tracker"))
    r1 = open_as(certs.Bundle(secrets / "robot-r1"))
    own, neighbour, other = Collector(), Collector(), Collector()
    r1.declare_subscriber(keys.pose("it", "r1"), own)
    r1.declare_subscriber(keys.position("it", "r2"), neighbour)  # a ring neighbour
    r1.declare_subscriber(keys.position("it", "r3"), other)  # not a neighbour
    pubs = [tracker.declare_publisher(k) for k in (keys.pose("it", "r1"), keys.position("it", "r2"),
                                                   keys.position("it", "r3"))]
    for k in range(20):
        for p in pubs:
            p.put(json.dumps({"k": k}).encode())
        if own.wait(lambda it: len(it) >= 1, 0.2) and neighbour.wait(lambda it: len(it) >= 1, 0.2):
            break
    assert own.wait(lambda it: len(it) >= 1, 10) and neighbour.wait(lambda it: len(it) >= 1, 10)
    assert other.items == []  # r3's position never reaches r1, over TLS as over usrpwd
    # r1's certificate does not let it speak as the tracker
    spy = Collector()
    tracker.declare_subscriber(keys.pose("it", "r2"), spy)
    r1.put(keys.pose("it", "r2"), b'{"forged": 1}')
    tracker.put(keys.pose("it", "r2"), b'{"real": 1}')
    assert spy.wait(lambda it: len(it) >= 1, 10)
    assert all(b"forged" not in p for _k, p in spy.items)


def _self_signed(folder: Path, cn: str) -> certs.Bundle:
    key, cert = certs.make_ca(cn)  # a certificate that signs itself
    folder.mkdir(mode=0o700)
    b = certs.Bundle(folder)
    b.key.write_bytes(certs.pem_key(key))
    b.cert.write_bytes(certs.pem_cert(cert))
    b.ca.write_bytes(certs.pem_cert(cert))
    return b


@pytest.mark.slow
def test_another_runs_certificate_a_self_signed_one_or_none_cannot_connect(tls_router, tmp_path):
    secrets, endpoint, open_as = tls_router
    (tmp_path / "other").mkdir(mode=0o700)
    other_run = certs.write_bundles(tmp_path / "other", "other", ["robot-r1"], [])["robot-r1"]
    forged = _self_signed(tmp_path / "self", "robot-r1")
    # and a stolen name: the real CA file, but a leaf signed by another CA with CN robot-r1
    mixed = tmp_path / "mixed"
    mixed.mkdir(mode=0o700)
    for name in (certs.KEY, certs.CERT):
        (mixed / name).write_bytes((other_run.folder / name).read_bytes())
    (mixed / certs.CA).write_bytes((secrets / "robot-r1" / certs.CA).read_bytes())
    for bundle in (other_run, forged, certs.Bundle(mixed)):
        with pytest.raises(zenoh.ZError):
            open_as(bundle, timeout_ms=2000)
    with pytest.raises(zenoh.ZError):  # no certificate at all
        open_as(None, timeout_ms=2000)
    assert open_as(certs.Bundle(secrets / "robot-r1"))  # while the right one still gets in


def test_fleet_run_with_tls_end_to_end(tmp_path):
    cfg = write_config(tmp_path, small_experiment("tlse2e", duration_s=5.0, clock={"mode": "lockstep"}))
    out = subprocess.run([sys.executable, "-m", "fleet", "run", str(cfg), "--out", str(tmp_path / "run"), "--tls"],
                         capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert out.returncode == 0, out.stdout + out.stderr
    run = json.loads((tmp_path / "run" / "run.json").read_text())
    assert run["tls"] and all(ep.startswith("tls/") for ep in run["endpoints"])
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["ticks_run"] == summary["ticks_recorded"] == 101
    assert not (tmp_path / "run" / "secrets").exists()


@pytest.mark.slow
def test_across_hosts_tls_is_the_default_and_insecure_says_so(tmp_path):
    cfg = write_config(tmp_path, small_experiment("lanflags"))
    out = subprocess.run([sys.executable, "-m", "fleet", "run", str(cfg), "--deploy", "lan", "--listen",
                          "tcp/0.0.0.0:0", "--out", str(tmp_path / "run")], capture_output=True, text=True,
                         cwd=ROOT, timeout=60)
    assert out.returncode == 2 and "--advertise tls/HOST:PORT" in out.stderr  # the cert must name the host
    out = subprocess.run([sys.executable, "-m", "fleet", "run", str(cfg), "--deploy", "lan", "--insecure",
                          "--startup-timeout", "5", "--out", str(tmp_path / "run2")], capture_output=True, text=True,
                         cwd=ROOT, timeout=60)
    assert "WARNING: --insecure: plain TCP across hosts" in out.stderr
    assert "fleet agent" in out.stdout and ".cred.json" in out.stdout
