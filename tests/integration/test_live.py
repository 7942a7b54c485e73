"""The live view: a real WebSocket client speaks Foxglove's protocol to `fleet run --live` and
`fleet sim --live`, subscribes to /scene and /tf, and gets the poses being recorded."""

from __future__ import annotations

import asyncio
import json
import re
import signal
import struct
import subprocess
import sys

import pytest
import websockets
from mcap.reader import make_reader

from fleet.analysis.reading import iter_messages
from tests.foxglove_decode import message_class, yaw
from tests.integration.conftest import ROOT, small_experiment, write_config

pytestmark = pytest.mark.integration
URL = re.compile(r"live view: (ws://[0-9.]+:[0-9]+)")


def live_url(proc: subprocess.Popen, lines: list[str]) -> str:
    """Read the child's output up to the URL it prints (the child dies -> the test fails)."""
    for line in proc.stdout:
        lines.append(line)
        m = URL.search(line)
        if m:
            return m[1]
    raise AssertionError("no live view URL printed:\n" + "".join(lines))


async def watch(url: str, frames: int, timeout_s: float = 60.0) -> tuple[list, int]:
    """Subscribe to /tf and /scene; return (log time, decoded FrameTransforms) of ``frames``
    /tf messages and how many /scene messages came meanwhile."""
    async with websockets.connect(url, subprotocols=["foxglove.sdk.v1", "foxglove.websocket.v1"]) as ws:
        channels: dict[str, dict] = {}
        subs: dict[int, str] = {}
        tf, scenes = [], 0
        async with asyncio.timeout(timeout_s):
            while len(tf) < frames:
                msg = await ws.recv()
                if isinstance(msg, str):
                    m = json.loads(msg)
                    if m["op"] == "advertise":
                        for c in m["channels"]:
                            channels[c["topic"]] = c
                        want = [(k, c) for k, c in enumerate(channels.values(), start=1)
                                if c["topic"] in ("/tf", "/scene") and c["topic"] not in subs.values()]
                        if want:
                            await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                                {"id": 100 + c["id"], "channelId": c["id"]} for _k, c in want]}))
                            subs.update({100 + c["id"]: c["topic"] for _k, c in want})
                    continue
                assert msg[0] == 1  # message data: opcode, subscription id, log time, payload
                sub, log_time = struct.unpack_from("<IQ", msg, 1)
                topic = subs[sub]
                c = channels[topic]
                assert c["schemaName"] == {"/tf": "foxglove.FrameTransforms", "/scene": "foxglove.SceneUpdate"}[topic]
                if topic == "/tf":
                    cls = message_class(c["schemaName"], c["schema"])
                    tf.append((log_time, cls.FromString(msg[13:])))
                else:
                    scenes += 1
        return tf, scenes


def assert_matches_truth(tf: list, path, robots: int) -> None:
    """Every pose received live is the truth recorded for that robot at that sim time."""
    truth = {}
    for topic, log_time, data in iter_messages(path):
        if topic.endswith("/truth"):
            truth[(topic.split("/")[-2], log_time)] = json.loads(data)
    checked = 0
    for log_time, frame in tf:
        seen = {t.child_frame_id for t in frame.transforms}
        assert {f"r{k}" for k in range(1, robots + 1)} <= seen
        for t in frame.transforms:
            if t.child_frame_id.endswith("/est") or t.child_frame_id == "fleet":
                continue
            rec = truth[(t.child_frame_id, log_time)]
            assert (t.translation.x, t.translation.y) == (rec["x"], rec["y"])
            assert yaw(t.rotation) == pytest.approx(rec["theta"], abs=1e-9)
            checked += 1
    assert checked >= len(tf) * robots


def test_fleet_run_live_serves_what_it_records(tmp_path):
    cfg = write_config(tmp_path, small_experiment("live", duration_s=600.0, clock={"mode": "lockstep"}))
    proc = subprocess.Popen([sys.executable, "-m", "fleet", "run", str(cfg), "--out", str(tmp_path / "run"),
                             "--live", "127.0.0.1:0"], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True)
    lines: list[str] = []
    try:
        url = live_url(proc, lines)
        tf, scenes = asyncio.run(watch(url, frames=20))
    finally:
        proc.send_signal(signal.SIGINT)  # the 600 s run is ended early, as a user would
        out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 130, "".join(lines) + out
    assert scenes > 0
    ests = [t for _lt, f in tf for t in f.transforms if t.child_frame_id.endswith("/est")]
    assert ests  # the fused estimate has its own frames
    assert_matches_truth(tf, tmp_path / "run" / "run.mcap", 5)
    with open(tmp_path / "run" / "run.mcap", "rb") as f:
        names = {c.topic for c in make_reader(f, validate_crcs=True).get_summary().channels.values()}
    assert {"/tf", "/scene", "/log"} <= names


def test_fleet_sim_live_paces_and_serves(tmp_path):
    cfg = write_config(tmp_path, small_experiment("simlive", duration_s=4.0, clock={"mode": "realtime",
                                                                                      "time_scale": 2.0}))
    proc = subprocess.Popen([sys.executable, "-m", "fleet", "sim", str(cfg), "--out", str(tmp_path / "s.mcap"),
                             "--live", "127.0.0.1:0"], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True)
    lines: list[str] = []
    url = live_url(proc, lines)
    tf, _scenes = asyncio.run(watch(url, frames=5))
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 0, "".join(lines) + out
    assert_matches_truth(tf, tmp_path / "s.mcap", 5)


def test_a_live_port_in_use_is_a_clear_error(tmp_path):
    import socket

    cfg = write_config(tmp_path, small_experiment("busy", duration_s=2.0, clock={"mode": "lockstep"}))
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        out = subprocess.run([sys.executable, "-m", "fleet", "run", str(cfg), "--out", str(tmp_path / "run"),
                              "--live", f"127.0.0.1:{port}"], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert out.returncode == 2, out.stdout + out.stderr
    assert f"--live 127.0.0.1:{port}: cannot serve there" in out.stderr and "Traceback" not in out.stderr


def ws_upgrade(sock, protocols: list[str]) -> bytes:
    """Send a WebSocket upgrade offering these subprotocols; the server's status line and headers."""
    import base64
    import os

    key = base64.b64encode(os.urandom(16)).decode()
    sock.sendall(f"GET / HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
                 f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n"
                 f"Sec-WebSocket-Protocol: {', '.join(protocols)}\r\n\r\n".encode())
    head = b""
    while b"\r\n\r\n" not in head:
        chunk = sock.recv(4096)
        if not chunk:
            break
        head += chunk
    return head


def stalled_viewer(port: int):
    """A viewer that subscribes to every channel the server offers and then never reads again
    (a frozen laptop, a suspended Foxglove tab): a raw socket with a tiny receive buffer."""
    import os
    import socket

    def frame(text: bytes) -> bytes:  # one masked client text frame (RFC 6455)
        mask = os.urandom(4)
        n = len(text)
        head = bytes([0x81]) + (bytes([0x80 | n]) if n < 126 else bytes([0x80 | 126]) + struct.pack(">H", n))
        return head + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(text))

    s = socket.socket()
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    s.connect(("127.0.0.1", port))
    head = ws_upgrade(s, ["foxglove.sdk.v1"])
    assert head.startswith(b"HTTP/1.1 101"), head
    # channel ids are small integers: subscribe to all of them without reading the advertisement
    s.sendall(frame(json.dumps({"op": "subscribe", "subscriptions": [
        {"id": k, "channelId": k} for k in range(1, 200)]}).encode()))
    return s


@pytest.mark.slow
def test_a_stalled_viewer_never_holds_up_the_run_or_its_end(tmp_path):
    import threading

    cfg = write_config(tmp_path, small_experiment("stall", duration_s=60.0, clock={"mode": "lockstep"}))
    proc = subprocess.Popen([sys.executable, "-m", "fleet", "run", str(cfg), "--out", str(tmp_path / "run"),
                             "--live", "127.0.0.1:0"], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True)
    lines: list[str] = []
    url = live_url(proc, lines)
    viewer = stalled_viewer(int(url.rsplit(":", 1)[1]))
    drain = threading.Thread(target=lambda: lines.extend(proc.stdout), daemon=True)  # keep the console flowing
    drain.start()
    try:
        proc.wait(timeout=150)
    finally:
        if proc.poll() is None:
            proc.kill()
        drain.join(10)
        viewer.close()
    out = "".join(lines)
    assert proc.returncode == 0, out
    assert "verdict    PASSED" in out
    assert json.loads((tmp_path / "run" / "summary.json").read_text())["passed"] is True
    assert not (tmp_path / "run" / "secrets").exists()


@pytest.mark.parametrize("offered,status", [
    (["foxglove.sdk.v1"], b"HTTP/1.1 101"),  # the Foxglove app, Lichtblick >= 1.22.1
    (["foxglove.sdk.v1", "foxglove.websocket.v1"], b"HTTP/1.1 101"),
    (["foxglove.websocket.v1"], b"HTTP/1.1 400"),  # @foxglove/ws-protocol 0.8, older Lichtblick (README)
])
def test_the_live_server_takes_the_subprotocols_the_readme_says(offered, status):
    import socket

    import foxglove

    from fleet.view.live import serve, stop

    server = serve(foxglove.Context(), "127.0.0.1", 0)
    try:
        with socket.create_connection(("127.0.0.1", server.port), timeout=10) as s:
            head = ws_upgrade(s, offered)
        assert head.startswith(status), head[:80]
    finally:
        assert stop(server)
