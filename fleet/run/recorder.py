"""The recorder: every sample under fleet/<run>/** into the run's MCAP, bytes as received.

The Zenoh callback only queues (key, payload, receive time, source stamp); one writer thread
owns the MCAP writer, so a slow disk or a burst grows the queue instead of losing samples or
stalling the session. The writer flushes at least every flush_s seconds, even when idle.
No payload can stop it: what on_message makes of a sample (the recorder process books the
clock and the commands, fleet.run.record) is guarded, and only a failing writer (a full disk)
ends the thread, which the supervisor then reports.
"""

from __future__ import annotations

import errno
import queue
import shutil
import threading
import time

import zenoh

from fleet.wire import keys
from fleet.analysis.recording import RecordingWriter
from fleet.view.viewer import ViewSpec

_STOP = object()
BATCH = 256  # samples written per wake-up of the writer thread, at most
RESERVE_BYTES = 2 << 20  # stop recording with this much disk left, so the file can still be closed and indexed
SPACE_EVERY_S = 0.5  # how often the free space is looked at
FLUSH_S = 0.5  # the longest a sample waits to reach the disk (each flush closes a chunk)


class DiskFull(OSError):
    def __init__(self, folder, free: int):
        super().__init__(errno.ENOSPC, f"the disk under {folder} is full ({free // 1024} KiB left)")


def _source_ns(ts: zenoh.Timestamp | None) -> int | None:
    if ts is None:
        return None
    return int(ts.get_time().timestamp() * 1e9)


class Recorder:
    def __init__(self, session: zenoh.Session, run: str, path, metadata: dict[str, str],
                 attachment: tuple[str, bytes] | None = None, on_message=None, flush_s: float | None = None,
                 view: ViewSpec | None = None, max_t: float = 1e7, start_ns: int | None = None):
        self.flush_s = FLUSH_S if flush_s is None else flush_s
        self.writer = RecordingWriter(path, metadata, attachment, flush_s=self.flush_s, view=view, max_t=max_t,
                                      start_ns=start_ns)
        self.on_message = on_message
        self.q: queue.SimpleQueue = queue.SimpleQueue()
        self.received = 0
        self.max_backlog = 0
        self.callback_errors = 0
        self.failure: str | None = None
        self.disk_full = False  # the writer failed with ENOSPC (or EDQUOT): the disk, not the data
        self._progress = threading.Condition()
        self._thread = threading.Thread(target=self._drain, name="recorder", daemon=True)
        self._thread.start()
        self.sub = session.declare_subscriber(keys.everything(run), self._on_sample)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        # short: the conversions wait for the writer thread
        self.q.put((str(sample.key_expr), sample.payload.to_bytes(), time.time_ns(), sample.timestamp))

    def _drain(self) -> None:
        try:
            self._write_all()
        except Exception as exc:  # the writer itself failed: the run is no longer observed
            # foxglove's writer reports a full disk as a generic I/O error: look at the disk
            self.disk_full = (getattr(exc, "errno", None) in (errno.ENOSPC, errno.EDQUOT)
                              or self._free() < RESERVE_BYTES)
            self.failure = str(exc) if isinstance(exc, DiskFull) else f"{type(exc).__name__}: {exc}"

    def _free(self) -> int:
        try:
            return shutil.disk_usage(self.writer.part.parent).free
        except OSError:
            return 1 << 62

    def _write_all(self) -> None:
        checked = 0.0
        while True:
            now = time.monotonic()
            if now - checked >= SPACE_EVERY_S:  # stop while the file can still be finished
                checked = now
                free = self._free()
                if free < RESERVE_BYTES:
                    raise DiskFull(self.writer.part.parent, free)
            try:
                batch = [self.q.get(timeout=self.flush_s)]
            except queue.Empty:
                self.writer.flush()
                continue
            try:  # take what has queued meanwhile: one wake-up and one notify per batch
                while len(batch) < BATCH:
                    batch.append(self.q.get_nowait())
            except queue.Empty:
                pass
            backlog = self.q.qsize() + len(batch)
            if backlog > self.max_backlog:
                self.max_backlog = backlog
            done = 0
            for item in batch:
                if item is _STOP:
                    break
                done += 1
                key, payload, recv_ns, stamp = item
                self.writer.write(key, payload, recv_ns, _source_ns(stamp))
                if self.on_message is not None:
                    try:
                        self.on_message(key, payload)
                    except Exception:  # a bug in the live view must not silence the recording
                        self.callback_errors += 1
            with self._progress:
                self.received += done
                self._progress.notify_all()
            if done < len(batch):
                return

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
        self.sub.undeclare()
        self.q.put(_STOP)
        self._thread.join()
        if self.failure is not None and not self.disk_full:
            return None
        try:  # a full disk stopped us with room left to close the file: it stays readable
            return self.writer.finish()
        except Exception:  # noqa: BLE001 - the .part stays for fleet recover
            return None
