"""Where a long run's supervisor memory goes: python -m bench.heap [--minutes 15] [--n 10] [--every 60].

Runs the same realtime experiment as bench.hour, with the supervisor (`fleet run`) in this
process. Every `--every` seconds it records the supervisor's RSS, the blocks Python's
allocator holds (sys.getallocatedblocks) and the live objects by type (gc). At the end it
prints, for the warm part of the run (from `--warm` minutes on), RSS growth beside the growth
of Python's blocks, and the types whose count grew most: if Python's blocks are flat while RSS
grows, what grows is native (the zenoh session, the MCAP writer, the allocator), not a Python
object a fix could drop.

With --writer RUN.mcap it instead feeds the recorder's MCAP writer alone (no zenoh, no run)
with that recording's traffic, re-stamped tick by tick, flushing every 10 ticks (0.5 s at
20 Hz) as the recorder does, and prints the RSS (after malloc_trim) every 3 000 ticks.

With --tracemalloc it also traces allocation sites (10 frames) and prints those that grew
most. That makes every allocation slower: on a loaded machine the supervisor then falls
behind real time and its recorder's backlog grows, which is the profile's cost, not a finding.
"""

from __future__ import annotations

import argparse
import ctypes
import gc
import os
import sys
import threading
import time
import tracemalloc
from collections import Counter
from pathlib import Path

import yaml

from bench.hour import experiment, proc_stats


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=15.0)
    ap.add_argument("--n", type=int, default=10)
    ap.add_argument("--every", type=float, default=60.0, help="sampling period [s]")
    ap.add_argument("--warm", type=float, default=3.0, help="minutes of warm-up left out of the growth")
    ap.add_argument("--top", type=int, default=15)
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--tracemalloc", action="store_true", help="trace allocation sites too (slow)")
    ap.add_argument("--flush-s", type=float, default=None, help="the recorder's flush period (its default if not given)")
    ap.add_argument("--trim", action="store_true",
                    help="call glibc's malloc_trim(0) before each sample: RSS then counts what is in use, "
                         "not what the allocator keeps free")
    ap.add_argument("--writer", type=Path, help="feed the MCAP writer alone with this recording's traffic")
    ap.add_argument("--ticks", type=int, default=15000, help="ticks fed with --writer")
    ap.add_argument("--no-view", action="store_true", help="with --writer: without the viewer channels")
    ap.add_argument("--no-message-indexes", action="store_true", help="with --writer: emit_message_indexes=False")
    args = ap.parse_args()
    if args.writer:
        return feed_writer(args)
    out = (args.out or Path("/tmp") / f"fleet-heap-{os.getpid()}").absolute()
    out.mkdir(parents=True, exist_ok=True)
    cfg = out / "heap.yaml"
    cfg.write_text(yaml.safe_dump(experiment(args.n, args.minutes)))

    if args.tracemalloc:
        tracemalloc.start(10)
    samples: list[tuple[float, float, float]] = []  # minute, RSS MB, Python's blocks (millions)
    types: list[tuple[float, Counter]] = []
    snaps: list[tuple[float, tracemalloc.Snapshot]] = []
    done = threading.Event()
    start = time.monotonic()

    def sample():
        while not done.wait(args.every):
            minute = (time.monotonic() - start) / 60.0
            if args.trim:
                ctypes.CDLL("libc.so.6").malloc_trim(0)
            rss = (proc_stats(os.getpid()) or {"rss_kb": 0})["rss_kb"] / 1024
            blocks = sys.getallocatedblocks() / 1e6
            samples.append((minute, rss, blocks))
            if minute >= args.warm:
                types.append((minute, Counter(type(o).__qualname__ for o in gc.get_objects())))
                if args.tracemalloc:
                    snaps.append((minute, tracemalloc.take_snapshot().filter_traces(
                        [tracemalloc.Filter(False, tracemalloc.__file__)])))
            print(f"  heap: min {minute:5.1f}  RSS {rss:6.1f} MB  Python blocks {blocks:6.3f} M", file=sys.stderr,
                  flush=True)

    threading.Thread(target=sample, daemon=True).start()
    from fleet.cli.main import main as fleet
    from fleet.run.recorder import writer as recorder

    if args.flush_s is not None:
        recorder.FLUSH_S = args.flush_s

    try:
        code = fleet(["run", str(cfg), "--out", str(out / "run")])
    finally:
        done.set()
    print(f"\nfleet run exited {code}")
    chunks = _chunks(out / "run" / "run.mcap")
    if chunks:
        print(f"the recording has {chunks} chunks ({chunks / (args.minutes * 60):.2f} a second): the writer keeps "
              "an index entry of each (~1 kB with 36 channels) until the file is closed")
    warm = [s for s in samples if s[0] >= args.warm]
    if len(warm) < 2 or len(types) < 2:
        print("too few warm samples")
        return
    (m0, r0, b0), (m1, r1, b1) = warm[0], warm[-1]
    print(f"from minute {m0:.1f} to {m1:.1f}: RSS {r0:.1f} -> {r1:.1f} MB ({100 * (r1 - r0) / r0:+.1f} %), "
          f"Python's allocated blocks {b0:.3f} -> {b1:.3f} M ({100 * (b1 - b0) / b0:+.1f} %)")
    grew = sorted(((c - types[0][1].get(t, 0), t, c) for t, c in types[-1][1].items()), reverse=True)
    print("live objects by type, most grown: " + ", ".join(f"{t} {d:+d} (to {c})" for d, t, c in grew[:8] if d > 0))
    if len(snaps) < 2:
        return
    first, last = snaps[0][1], snaps[-1][1]
    print(f"\nallocation sites that grew most, minute {snaps[0][0]:.1f} -> {snaps[-1][0]:.1f}:")
    for stat in last.compare_to(first, "traceback")[: args.top]:
        if stat.size_diff <= 0:
            break
        print(f"{stat.size_diff / 1024:+9.1f} kB  {stat.count_diff:+7d} blocks")
        for line in stat.traceback.format(limit=6):
            print("      " + line)


def _rss_trimmed() -> float:
    ctypes.CDLL("libc.so.6").malloc_trim(0)
    return (proc_stats(os.getpid()) or {"rss_kb": 0})["rss_kb"] / 1024


def feed_writer(args) -> None:
    import functools
    import json

    import fleet.analysis.reading as rd
    import fleet.analysis.recording as rec
    from fleet.config_io import parse_experiment
    from fleet.view.viewer import spec_for

    ticks: list[list[tuple[str, dict]]] = []
    for topic, _t, data in rd.iter_messages(args.writer):  # 100 ticks of traffic, after the start
        if topic.endswith("/clock"):
            if len(ticks) >= 300:
                break
            ticks.append([])
        if ticks:
            ticks[-1].append((topic, json.loads(data)))
    ticks = ticks[200:]
    if args.no_message_indexes:
        rec.MCAPWriteOptions = functools.partial(rec.MCAPWriteOptions, emit_message_indexes=False)
    view = None if args.no_view else spec_for(parse_experiment(experiment(args.n, 60)))
    out = (args.out or Path("/tmp") / f"fleet-heap-{os.getpid()}").absolute()
    w = rec.RecordingWriter(out / "fed.mcap", {"bench": "heap"}, flush_s=1e9, view=view)
    print(f"{'ticks':>6}  {'RSS [MB]':>8}")
    for k in range(args.ticks + 1):
        t = round(k * 0.05, 6)
        for topic, m in ticks[k % len(ticks)]:
            w.write(topic, json.dumps({**m, **({"t": t} if "t" in m else {}),
                                       **({"seq": k} if "seq" in m else {})}).encode())
        if k % 10 == 0:
            w.flush()
        if k % 3000 == 0:
            print(f"{k:6d}  {_rss_trimmed():8.1f}", flush=True)
    w.finish()
    print(f"{_chunks(out / 'fed.mcap')} chunks; viewer errors {w.viewer_errors}")


def _chunks(path: Path) -> int:
    from mcap.reader import make_reader

    try:
        with open(path, "rb") as f:
            return len(make_reader(f).get_summary().chunk_indexes)
    except Exception:  # noqa: BLE001 - no file, or one left unfinished: nothing to count
        return 0


if __name__ == "__main__":
    main()
