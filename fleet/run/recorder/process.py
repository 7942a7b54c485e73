"""The recorder process (python -m fleet.run.recorder): every sample under fleet/<run>/** into
the run's MCAP, bytes as received, and nothing else on its path.

It has its own session (the supervisor's identity) and its own interpreter, so the supervisor's
progress line, viewer and live server never compete with it for a GIL. What it keeps of the
run's clock (fleet.run.ticks) comes from numbers read out of the bytes, not from decoding.

Talks to the supervisor over its pipes:
- stdin: one JSON line (metadata, attachments (name, base64 bytes, media type), start_ns, max_t, last_seq), then frames: ``V``
  + (topic index, log time, length) + the viewer's encoded message, to write on /tf, /scene,
  /log or /metrics; ``C``: stop, write out the backlog, finish the file. End of file (the
  supervisor is gone) finishes the file too.
- stdout: JSON lines: ``{"ready": ...}`` once its subscriber and then its liveliness token are
  declared (a router that forwards the token has the subscription), a status line when the
  counts change (at most every STATUS_S), and ``{"final": ...}`` with what the file holds.
SIGINT and SIGTERM do not stop it: the supervisor decides when the recording ends.
"""

from __future__ import annotations

import argparse
import base64
import json
import signal
import struct
import sys
import threading

from fleet.cli.args import add_zenoh_arguments
from fleet.run.recorder.writer import Recorder
from fleet.run.ticks import TickBook
from fleet.view.scan import scan_number
from fleet.wire import keys
from fleet.wire.transport import open_client

STATUS_S = 0.02  # the longest a change of the counts waits to reach the supervisor (the end of a run waits on them)
STOPPED_S = 2.0  # the longest the end waits, with no sample coming, for the supervisor's 'stopped' event
FRAME = struct.Struct(">BQI")  # topic index, log time [ns], payload length


class Book:
    """Feeds the TickBook from the written samples' bytes (the writer thread calls it)."""

    def __init__(self, run: str, book: TickBook):
        self.book = book
        self._kinds: dict[str, tuple[str, str | None] | None] = {}
        self._clock = keys.clock(run)
        self._supervisor = keys.supervisor_events(run)
        self._run = run
        self.stopped = threading.Event()  # the supervisor's 'stopped' event is recorded

    def _kind(self, key: str):
        k = self._kinds.get(key, False)
        if k is False:
            k = None
            if key == self._clock:
                k = ("clock", None)
            elif key == self._supervisor:
                k = ("supervisor", None)
            else:
                p = keys.try_parse(key)  # a key of no known form is recorded, not booked
                if p is not None and p.run == self._run and p.kind == "robot" and p.topic == "cmd":
                    k = ("cmd", p.robot)
            self._kinds[key] = k
        return k

    def __call__(self, key: str, payload: bytes) -> None:
        k = self._kind(key)
        if k is None:
            return
        if k[0] == "supervisor":
            if b'"kind":"stopped"' in payload:
                self.stopped.set()
            return
        seq = scan_number(payload, b'"seq":')
        if k[0] == "clock":
            self.book.on_clock(seq, scan_number(payload))
        else:
            self.book.on_cmd(k[1], seq, scan_number(payload))


_orphaned = threading.Event()  # stdout is gone (the supervisor died): the file is still finished


def emit(obj: dict) -> None:
    if _orphaned.is_set():
        return
    try:
        sys.stdout.write(json.dumps(obj) + "\n")
        sys.stdout.flush()
    except (BrokenPipeError, OSError, ValueError):
        _orphaned.set()


def status(rec: Recorder, book: TickBook) -> dict:
    with book.cv:
        answered = dict(book.answered)
        ticks = book.n_ticks
    return {"received": rec.received, "ticks": ticks, "answered": answered, "max_backlog": rec.max_backlog,
            "failure": rec.failure}


def read_frames(stream, rec: Recorder, done: threading.Event) -> None:
    """The supervisor's frames, until 'C' or the end of the pipe."""
    try:
        while True:
            kind = stream.read(1)
            if kind != b"V":
                return
            index, log_time, n = FRAME.unpack(stream.read(FRAME.size))
            rec.writer.write_view(index, stream.read(n), log_time)
    except Exception:  # noqa: BLE001 - a broken pipe or frame ends the run's recording, as EOF
        return
    finally:
        done.set()


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m fleet.run.recorder", description=__doc__.splitlines()[0])
    p.add_argument("--run", required=True)
    p.add_argument("--credentials", default=None)
    p.add_argument("--out", required=True)
    add_zenoh_arguments(p)
    args = p.parse_args(argv)
    # the supervisor ends the recording (stdin); a signal to the group must not cut it short
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    stdin = sys.stdin.buffer
    head = json.loads(stdin.readline())
    book = TickBook(int(head["last_seq"]))
    attached = [(name, base64.b64decode(data), media) for name, data, media in head.get("attachments", ())]
    booked = Book(args.run, book)
    session = open_client(args, args.credentials)
    try:
        rec = Recorder(session, args.run, args.out, head["metadata"],
                       attached,
                       on_message=booked, max_t=float(head["max_t"]),
                       start_ns=int(head["start_ns"]), hot_keys=head.get("keys", ()))
        token = session.liveliness().declare_token(keys.recorder_alive(args.run))
        emit({"ready": True})
        done = threading.Event()
        threading.Thread(target=read_frames, args=(stdin, rec, done), name="frames", daemon=True).start()
        last = None
        while not done.wait(STATUS_S):
            now = status(rec, book)
            if now != last:
                emit(now)
                last = now
        # the supervisor said 'stopped' after every other process had gone: with its event
        # recorded, so is all they sent before (one router, first in first out)
        # (behind a backlog it comes late: wait as long as samples keep coming)
        seen = -1
        while not booked.stopped.wait(STOPPED_S) and rec.received != seen and rec.alive():
            seen = rec.received
        token.undeclare()
        path = rec.close()
        emit({"final": True, "path": None if path is None else str(path), "failure": rec.failure,
              "disk_full": rec.disk_full, "received": rec.received, "max_backlog": rec.max_backlog,
              "callback_errors": rec.callback_errors, "counts": rec.counts,
              "ticks": book.n_ticks, "recorded": book.recorded(),
              "answered": book.answered, "cmd_gap_s": book.cmd_gap_s})
    finally:
        session.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
