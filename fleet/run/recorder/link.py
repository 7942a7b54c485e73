"""The supervisor's end of the recorder process (fleet.run.recorder.process): start it, hand it the
viewer's frames, follow its counts, and end it (RecorderProcess; Recording, one part of a run:
fleet.run.context).

Everything the verdict needs from the recorder (ticks recorded and which are missing, the
newest tick each robot's recorded commands answer, link gaps, a failure, a full disk) comes
from its status lines, so the verdict speaks of the file, not of what the supervisor saw.
"""

from __future__ import annotations

import base64
import json
import subprocess
import threading
import time
from pathlib import Path

import zenoh

from fleet.config_io import attachments, config_metadata
from fleet.errors import StartupError
from fleet.run.children import Child, ForkServer, python_argv, spawn
from fleet.run.context import RunContext
from fleet.run.recorder.process import FRAME
from fleet.run.ticks import gaps_over, missing_from
from fleet.view import live as live_view
from fleet.wire import acl, keys, transport

CLOSE_S = 120.0  # the longest the end of a run waits for the recorder to write out its backlog and close


class RecorderProcess:
    def __init__(self, logdir: Path, args: list[str], head: dict, forks: ForkServer | None = None):
        if forks is not None:  # a fork of a warm process: its imports (~0.4 s of CPU) paid once a run
            self.child: Child = forks.spawn("recorder", "fleet.run.recorder", args, logdir, pipes=True)
        else:
            self.child = spawn("recorder", python_argv("fleet.run.recorder", *args), logdir,
                               stdout_pipe=True, stdin_pipe=True)
        self._cv = threading.Condition()
        self.ready = False
        self.state: dict = {"received": 0, "ticks": 0, "answered": {}, "max_backlog": 0, "failure": None}
        self.final: dict | None = None
        self._eof = False
        self._pipe = threading.Lock()
        self.frames_lost = 0  # viewer frames the recorder could no longer take (it had died)
        threading.Thread(target=self._read, name="recorder-status", daemon=True).start()
        self._send((json.dumps(head) + "\n").encode())

    def _read(self) -> None:
        for raw in self.child.proc.stdout:
            try:
                msg = json.loads(raw)
            except ValueError:
                continue
            with self._cv:
                if msg.get("ready"):
                    self.ready = True
                elif msg.get("final"):
                    self.final = msg
                else:
                    self.state = msg
                self._cv.notify_all()
        with self._cv:
            self._eof = True
            self._cv.notify_all()

    def _send(self, data: bytes) -> bool:
        with self._pipe:
            try:
                self.child.proc.stdin.write(data)
                self.child.proc.stdin.flush()
                return True
            except (BrokenPipeError, OSError, ValueError):
                return False

    def send_view(self, index: int, payload: bytes, log_time: int) -> None:
        """A viewer message for the recording (fleet.view.viewer's sink)."""
        if not self._send(b"V" + FRAME.pack(index, log_time, len(payload)) + payload):
            self.frames_lost += 1

    def wait_ready(self, timeout_s: float) -> bool:
        with self._cv:
            return self._cv.wait_for(lambda: self.ready or self._eof, timeout_s) and self.ready

    def alive(self) -> bool:
        return self.child.alive() and self.state.get("failure") is None

    @property
    def failure(self) -> str | None:
        state = self.final or self.state
        if state.get("failure"):
            return state["failure"]
        if not self.child.alive() and self.final is None:
            return f"the recorder process exited with code {self.child.proc.returncode} (see {self.child.log})"
        return None

    @property
    def disk_full(self) -> bool:
        return bool((self.final or {}).get("disk_full"))

    def wait_recorded(self, ticks: int, stall_s: float) -> bool:
        """Block until ticks 0 .. ticks-1 are recorded (their count), or the recorder has
        written nothing for stall_s: a recorder behind a backlog is waited for as long as it
        makes progress (the recording is then complete), one that is stuck is not."""
        with self._cv:
            seen = -1
            while self.state["ticks"] < ticks and not self._eof:
                if self.state["received"] == seen:
                    return False
                seen = self.state["received"]
                self._cv.wait_for(lambda: self.state["ticks"] >= ticks or self._eof
                                  or self.state["received"] != seen, stall_s)
            return self.state["ticks"] >= ticks

    def wait_answered(self, seq: int, robots, timeout_s: float) -> bool:
        def done():
            answered = self.state["answered"]
            return all(answered.get(r, -1) >= seq for r in robots)

        with self._cv:
            return self._cv.wait_for(lambda: done() or self._eof, timeout_s) and done()

    def close(self, timeout_s: float = CLOSE_S) -> Path | None:
        """Tell it to finish (it writes out its backlog first); the file's path, or None."""
        self._send(b"C")
        with self._pipe:
            try:
                self.child.proc.stdin.close()
            except OSError:
                pass
        with self._cv:
            self._cv.wait_for(lambda: self.final is not None or self._eof, timeout_s)
        if self.final is None:  # it never finished the file: do not leave it writing
            self.reap(0.0)
        path = (self.final or {}).get("path")  # the file is finished once the final line is out
        return None if path is None else Path(path)

    def reap(self, timeout_s: float = 5.0) -> int:
        """Wait for the process to leave (its session and interpreter close after the final
        line: no need to hold the summary for that), killing it past timeout_s."""
        try:
            self.child.proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            self.child.proc.kill()
            self.child.proc.wait()
        return self.child.proc.returncode

    # what the file holds, once closed (from the final line; the running counts before)
    def recorded(self) -> int:
        return int((self.final or self.state)["ticks"])

    def missing_ticks(self, ticks: int) -> list[tuple[int, int]]:
        return missing_from([tuple(r) for r in (self.final or {}).get("recorded", [])], ticks)

    def gaps(self, longer_than_s: float) -> dict[str, float]:
        return gaps_over((self.final or {}).get("cmd_gap_s", {}), longer_than_s)


class Recording:
    """Starting and ending a run's recording."""

    def __init__(self, ctx: RunContext):
        self.ctx = ctx
        self.recorder: RecorderProcess | None = None
        self.start_ns = 0  # the recording's timeline starts here; the viewer draws on it
        self.processes: dict = {}  # what the recorder and the observer had to do, for summary.json
        self.disk_full = False

    def start(self, session: zenoh.Session, endpoint: str) -> RecorderProcess:
        """The recorder process, subscribed and ready before anything runs: its token, declared
        after its subscriber on the same link, has come through the router, so the router
        routes to it everything published from now on."""
        ctx, exp = self.ctx, self.ctx.exp
        self.start_ns = time.time_ns()
        rate = exp.tracker.pose_hz
        head = {"metadata": config_metadata(exp),
                "attachments": [[name, base64.b64encode(data).decode(), media]
                                for name, data, media in attachments(exp, ctx.config_text)],
                "start_ns": self.start_ns, "max_t": exp.duration_s + 1.0,
                "last_seq": int(round(exp.duration_s * rate)) + 1,
                "keys": keys.per_tick(ctx.run, exp.robots.id_list(), exp.transport() == "view")}
        rec = RecorderProcess(ctx.folder / "logs", [
            f"--run={ctx.run}", f"--credentials={ctx.cred(acl.SUPERVISOR)}", f"--connect={endpoint}",
            f"--out={ctx.folder / 'run.mcap'}", *ctx.zenoh_flags()], head, ctx.forks)
        token = keys.recorder_alive(ctx.run)
        watch = transport.TokenWatch(session, token)
        try:
            up = rec.wait_ready(ctx.startup_s) and not watch.wait_for({token}, ctx.startup_s)
        finally:
            watch.close()
        if not up:
            rec.close(5.0)
            raise StartupError(f"the recorder did not come up (see {rec.child.log}): {rec.child.tail(2)}")
        self.recorder = rec
        return rec

    def end(self, session: zenoh.Session, observer, live, reason: str) -> None:
        """Say 'stopped' (the recorder closes once it has recorded it), draw the last frame,
        and close the file; the live server is let go within its deadline."""
        ctx, recorder = self.ctx, self.recorder
        ctx.event(session, "stopped", reason)
        if observer is not None:
            observer.close()
        recorder.close()
        final = recorder.final or {}
        self.processes = {
            "recorder": {k: final.get(k) for k in ("received", "max_backlog", "callback_errors")}
            | {"viewer_frames_lost": recorder.frames_lost},
            "observer": None if observer is None else {"max_backlog": observer.max_backlog,
                                                       "errors": observer.errors}}
        if live is not None and not live_view.stop(live):
            ctx.say(f"live view: a viewer did not let go within {live_view.STOP_S:g} s; left behind")
        if recorder.failure and reason != "recorder-died":
            ctx.faults.append(f"the recorder stopped: {recorder.failure}")
        self.disk_full = recorder.disk_full
