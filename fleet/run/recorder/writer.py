"""The recorder: every sample under fleet/<run>/** into the run's MCAP, bytes as received.

The subscriber delivers into its own FIFO channel (zenoh's handler, in Rust); one writer
thread pulls from it and owns the MCAP writer, so no Python runs on zenoh's threads and a
sample costs no hand-off between Python threads (a callback and a queue cost 2-3 times the
CPU a sample, docs/benchmarks.md). A slow disk or a burst fills the channel, and past its
capacity holds the session back, instead of losing samples. A timer flushes at least every
flush_s seconds, even when idle. No payload can stop it: what on_message makes of a sample
(the recorder process books the clock and the commands, fleet.run.recorder.process) is guarded, and
only a failing writer (a full disk) ends the thread, which the supervisor then reports.
"""

from __future__ import annotations

import errno
import shutil
import threading
import time

import zenoh

from fleet.wire import keys, transport
from fleet.analysis.recording import RecordingWriter
from fleet.view.viewer import ViewSpec

PUBLISH_EVERY = 256  # samples written between updates of `received` while behind (and each time caught up)
CAPACITY = 1 << 16  # samples the channel holds while the writer is behind
RESERVE_BYTES = 2 << 20  # stop recording with this much disk left, so the file can still be closed and indexed
SPACE_EVERY_S = 0.5  # how often the free space is looked at
FLUSH_S = 0.5  # the longest a sample waits to reach the disk (each flush closes a chunk)
# A tick's samples come in a burst (views, truth, then the commands, over a few ms). Caught up,
# the writer blocks for the next sample and then lets the rest of its burst queue for this long
# before writing: one wake-up a burst instead of one a sample (a wake-up cost more CPU than
# the write itself, docs/benchmarks.md). Not a synchronisation: nothing waits on the recorder
# at this grain (the disk sees a sample within FLUSH_S either way).
BURST_S = 0.002


class DiskFull(OSError):
    def __init__(self, folder, free: int):
        super().__init__(errno.ENOSPC, f"the disk under {folder} is full ({free // 1024} KiB left)")


def _source_ns(ts: zenoh.Timestamp | None) -> int | None:
    if ts is None:
        return None
    # the HLC's NTP64 straight to ns: exact, and 1/7 of the CPU of a datetime's timestamp()
    # (microseconds through a float), paid on every sample
    return ts.get_time_as_ntp64().as_nanos()


class Recorder:
    def __init__(self, session: zenoh.Session, run: str, path, metadata: dict[str, str],
                 attachments=(), on_message=None, flush_s: float | None = None,
                 view: ViewSpec | None = None, max_t: float = 1e7, start_ns: int | None = None,
                 hot_keys=()):
        self.flush_s = FLUSH_S if flush_s is None else flush_s
        self.writer = RecordingWriter(path, metadata, attachments, flush_s=self.flush_s, view=view, max_t=max_t,
                                      start_ns=start_ns)
        self.on_message = on_message
        self.received = 0
        self.max_backlog = 0  # the most samples found waiting at once
        self.callback_errors = 0
        self.failure: str | None = None
        self.disk_full = False  # the writer failed with ENOSPC (or EDQUOT): the disk, not the data
        self._progress = threading.Condition()
        self._closing = threading.Event()  # close() was called: the flush timer ends, and the stop put ends the writer
        self._session = session
        # close() puts here from this Zenoh session: the writer, blocked in the channel's recv, ends on it
        self._stop_key = keys.recorder_stop(run)
        # the run's frequent keys (keys.per_tick) declared: their samples take cached routes
        self._declared = transport.declare_keys(session, hot_keys)
        self.sub = session.declare_subscriber(keys.everything(run), zenoh.handlers.FifoChannel(CAPACITY))
        self._thread = threading.Thread(target=self._drain, name="recorder", daemon=True)
        self._thread.start()
        self._timer = threading.Thread(target=self._flusher, name="recorder-flush", daemon=True)
        self._timer.start()

    def _flusher(self) -> None:
        """Idle or not, what was written reaches the disk within flush_s (bounds a crash's loss)."""
        while not self._closing.wait(self.flush_s):
            if not self._thread.is_alive():
                return
            try:
                self.writer.flush_if_due()
            except Exception:  # noqa: BLE001 - the writer thread meets the same error and reports it
                return

    def _drain(self) -> None:
        try:
            self._write_all()
        except Exception as exc:  # the writer itself failed: the run is no longer observed
            # foxglove's writer reports a full disk as a generic I/O error: look at the disk
            self.disk_full = (getattr(exc, "errno", None) in (errno.ENOSPC, errno.EDQUOT)
                              or self._free() < RESERVE_BYTES)
            self.failure = str(exc) if isinstance(exc, DiskFull) else f"{type(exc).__name__}: {exc}"
        finally:
            try:  # here: a thread blocked in recv holds the subscriber; an undrained one would stall the session
                self.sub.undeclare()
            except zenoh.ZError:
                pass
            transport.undeclare_keys(self._session, self._declared)

    def _free(self) -> int:
        try:
            return shutil.disk_usage(self.writer.part.parent).free
        except OSError:
            return 1 << 62

    def _published(self, n: int) -> None:
        with self._progress:
            self.received += n
            self._progress.notify_all()

    def _write_all(self) -> None:
        checked = 0.0
        written = 0  # written since the count was last published (once the channel is empty)
        waiting = 0  # samples found waiting since the channel was last empty
        on_message, sub = self.on_message, self.sub
        while True:
            try:
                s = sub.try_recv()
                if s is None:  # caught up: say so, then block for the next
                    self._published(written)
                    written = waiting = 0
                    s = sub.recv()
                    time.sleep(BURST_S)
                else:
                    waiting += 1
                    if waiting > self.max_backlog:
                        self.max_backlog = waiting
            except zenoh.ZError:  # the session closed under us
                break
            key, payload = str(s.key_expr), s.payload.to_bytes()
            if key == self._stop_key and self._closing.is_set():
                break
            self.writer.write(key, payload, time.time_ns(), _source_ns(s.timestamp))
            written += 1
            if written >= PUBLISH_EVERY:  # a long backlog still shows its progress
                self._published(written)
                written = 0
            if on_message is not None:
                try:
                    on_message(key, payload)
                except Exception:  # noqa: BLE001 - a bug in the bookkeeping must not silence the recording
                    self.callback_errors += 1
            now = time.monotonic()
            if now - checked >= SPACE_EVERY_S:  # stop while the file can still be finished
                checked = now
                free = self._free()
                if free < RESERVE_BYTES:
                    raise DiskFull(self.writer.part.parent, free)
        self._published(written)

    def alive(self) -> bool:
        return self._thread.is_alive()

    def wait_received(self, n: int, timeout_s: float) -> bool:
        """Block until n samples have been written (or the deadline passes)."""
        end = time.monotonic() + timeout_s
        with self._progress:
            while self.received < n:
                left = end - time.monotonic()
                if left <= 0:
                    return False
                self._progress.wait(left)
            return True

    @property
    def counts(self) -> dict[str, int]:
        return dict(self.writer.counts)

    def close(self):
        """Stop receiving, write out the backlog, finish the file. Returns its path."""
        self._closing.set()
        if self._thread.is_alive():
            self._session.put(self._stop_key, b"stop")  # what the channel holds before it is written
        self._thread.join()
        self._timer.join()
        if self.failure is not None and not self.disk_full:
            return None
        try:  # a full disk stopped us with room left to close the file: it stays readable
            return self.writer.finish()
        except Exception:  # noqa: BLE001 - the .part stays for fleet recover
            return None
