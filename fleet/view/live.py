"""The live view: Foxglove's WebSocket server on the recording's own context, so a viewer
sees exactly the channels being written (docs/design.md, "Live")."""

from __future__ import annotations

import foxglove

DEFAULT = ("127.0.0.1", 8765)


def parse_address(text: str | None) -> tuple[str, int]:
    """HOST:PORT, :PORT or HOST (default 127.0.0.1:8765); ValueError with the reason."""
    if not text:
        return DEFAULT
    host, sep, port = text.rpartition(":")
    if not sep:
        host, port = text, str(DEFAULT[1])
    host = host.strip("[]") or DEFAULT[0]
    if not port.isdigit() or not 0 <= int(port) <= 65535:
        raise ValueError(f"--live {text!r}: the port must be a number from 0 to 65535")
    return host, int(port)


def serve(context: foxglove.Context, host: str, port: int, name: str = "fleet") -> foxglove.WebSocketServer:
    """Start serving; prints where to point Foxglove. Port 0 picks a free port. StartupError
    (exit 2, one line) when the address cannot be served, e.g. a port in use."""
    from fleet.errors import StartupError

    try:
        server = foxglove.start_server(name=name, host=host, port=port, context=context)
    except RuntimeError as exc:
        raise StartupError(f"--live {host}:{port}: cannot serve there: {exc}") from None
    url = f"ws://{host}:{server.port}"
    print(f"live view: {url}  (Foxglove: Open connection -> Foxglove WebSocket -> {url})", flush=True)
    return server


STOP_S = 2.0  # how long the end of a run waits for the live server to let its viewers go


def stop(server: foxglove.WebSocketServer, timeout_s: float = STOP_S) -> bool:
    """Stop serving, waiting at most timeout_s: foxglove-sdk's stop() waits for every client's
    socket to drain, so a viewer that subscribed and stopped reading would hold it (and the
    run's end, and its signals) forever. Past the deadline the server is left to die with the
    process; False says so."""
    import threading

    t = threading.Thread(target=server.stop, name="live-stop", daemon=True)
    t.start()
    t.join(timeout_s)
    return not t.is_alive()
