"""A role's Python work a tick, in one process with no router: what a change to that role's
code saves, measured apart from the rest of a run (the full run's CPU a tick varied by up to
60 % between windows of one session here; single runs of this vary too, hence the
interleaving and the least of the runs).

    python -m bench.inproc tracker|agent|supervisor [--n 5 50] [--against REV] [--pairs 3]
    python -m bench.inproc agent|tracker|arith --gaps 0 5 40 [--churn-mb 64] [--spin] [--decoded]

tracker: TrackerNode on a zenoh peer session with nothing to talk to, each tick commands for
every robot, publish_tick and the core's step (lockstep, complete, noise on, views).
agent: AgentNode.handle and maybe_act on views of n - 1 neighbours as the tracker encodes them.
supervisor: the observer's work on a recorded lockstep run of n robots (made first, 20 s, in a
temporary folder): every truth sample through Progress and the Viewer, the fused poses as the
observer's rings give them. --against REV runs the same on git revision REV (a worktree),
interleaved with the working tree, --pairs times, and prints both: the least of the runs
first (interference on a shared VM only ever adds CPU time; runs of one code differ by up to
60 % here), then the median.

--gaps G ...: the same work a tick (agent or tracker), timed on the thread's own CPU clock, with
the thread asleep G ms between ticks (0: back to back; 50: a 20 Hz run's rhythm), and the
thread's context switches a tick; --churn-mb M runs beside it a process that streams M MB
through memory without pause (another process's working set, as a run's others are); --spin
passes the gap in a busy loop instead, so the core never idles; --decoded (agent) hands the
agent views decoded beforehand, so its tick is all but the decoding: what the tick would cost
with a payload that cost nothing to decode; arith's tick is n x 1 000 integer additions, work
that touches a handful of objects. What a tick costs once it wakes from sleep, against the same
tick hot.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TICKS = 600


def _tracker(n: int) -> float:
    import time

    import zenoh

    with zenoh.open(_lonely()) as s:
        node, tick = _tracker_ticks(s, n)
        try:
            for _ in range(50):
                tick()
            t0 = time.process_time()
            for _ in range(TICKS):
                tick()
            return (time.process_time() - t0) / TICKS * 1000
        finally:
            node.close()


def _tracker_ticks(s, n: int):
    """A tracker on session s at n robots, and its tick: every robot's command, publish_tick
    and the core's step (lockstep, complete, noise on, views)."""
    import threading

    from bench.common import config
    from fleet.config_io import parse_experiment
    from tracker_sim.node import TrackerNode

    exp = parse_experiment(config(n, "complete", "lockstep", 20.0, True, 4 * TICKS, "view"))
    node = TrackerNode(s, exp, "inproc", threading.Event(), log=lambda m: None)
    c = node.core

    def tick():
        for rid in c.ids:
            c.set_command(rid, 0.1, 0.2, c.t)
        node.publish_tick()
        c.step()
    return node, tick


def _agent(n: int) -> float:
    import threading
    import time

    import zenoh

    from bench.common import config
    from fleet.config_io import parse_experiment
    from fleet.wire.messages import Seen, View, agent_config_for, encode
    from agents.node import AgentNode

    exp = parse_experiment(config(n, "complete", "lockstep", 20.0, True, 4 * TICKS, "view"))  # every view in the run
    cfg = agent_config_for(exp, "inproc", "r1")
    views = [encode(View(seq=k, t=k * 0.05, x=0.01 * k, y=0.0, theta=0.3, cov=[1e-4] * 9,
                         seen=[Seen(id=f"r{j}", x=0.3 * j + 0.001 * k, y=1.0 + 0.01 * j) for j in range(2, n + 1)]))
             for k in range(1, 2 * TICKS + 1)]
    with zenoh.open(_lonely()) as s:
        node = AgentNode(s, cfg, threading.Event(), log=lambda m: None)
        try:
            for v in views[:TICKS]:
                with node.lock:
                    node.handle("view", None, v)
                    node.maybe_act()
            t0 = time.process_time()
            for v in views[TICKS:]:
                with node.lock:
                    node.handle("view", None, v)
                    node.maybe_act()
            spent = time.process_time() - t0
            if node.counts["commands"] != 2 * TICKS:
                raise RuntimeError(f"the agent answered {node.counts['commands']} of {2 * TICKS} views")
            return spent / TICKS * 1000
        finally:
            node.close()


def _gapped(role: str, n: int, gap_ms: float, spin: bool = False, decoded: bool = False
            ) -> tuple[float, float, float]:
    """(CPU ms a tick on the thread's clock, voluntary and involuntary context switches a tick)
    of the role's work with the thread asleep gap_ms between ticks (spin: busy in a loop that
    touches nothing instead, so the core never idles; decoded: the agent's views decoded
    before the clock starts)."""
    import resource
    import threading
    import time

    import zenoh

    from bench.common import config
    from fleet.config_io import parse_experiment

    ticks = 200 if gap_ms >= 5 else TICKS
    with zenoh.open(_lonely()) as s:
        if role == "agent":
            from agents.node import AgentNode
            from fleet.wire.messages import Seen, View, agent_config_for, decode, encode

            exp = parse_experiment(config(n, "complete", "lockstep", 20.0, True, 4 * TICKS, "view"))
            node = AgentNode(s, agent_config_for(exp, "inproc", "r1"), threading.Event(), log=lambda m: None)
            payloads = [encode(View(seq=k, t=k * 0.05, x=0.01 * k, y=0.0, theta=0.3, cov=[1e-4] * 9,
                                    seen=[Seen(id=f"r{j}", x=0.3 * j + 0.001 * k, y=1.0 + 0.01 * j)
                                          for j in range(2, n + 1)])) for k in range(1, ticks + 52)]
            if decoded:  # the tick is all but the decoding
                views, take = iter([decode(View, p, node.view_bytes) for p in payloads]), node._on_view
            else:
                views, take = iter(payloads), lambda payload: node.handle("view", None, payload)

            def tick():
                with node.lock:
                    take(next(views))
                    node.maybe_act()
        elif role == "arith":  # the floor: n x 1 000 integer additions, a handful of objects touched
            node = None

            def tick():
                total = 0
                for i in range(n * 1000):
                    total += i
        else:
            node, tick = _tracker_ticks(s, n)
        try:
            for _ in range(50):
                tick()
            spent = 0.0
            r0 = resource.getrusage(resource.RUSAGE_THREAD)
            for _ in range(ticks):
                if gap_ms and spin:
                    end = time.perf_counter() + gap_ms / 1000
                    while time.perf_counter() < end:
                        pass
                elif gap_ms:
                    time.sleep(gap_ms / 1000)
                t0 = time.thread_time()
                tick()
                spent += time.thread_time() - t0
            r1 = resource.getrusage(resource.RUSAGE_THREAD)
            return (spent / ticks * 1000, (r1.ru_nvcsw - r0.ru_nvcsw) / ticks, (r1.ru_nivcsw - r0.ru_nivcsw) / ticks)
        finally:
            if node is not None:
                node.close()


def churn(mb: int) -> None:
    """Stream mb MB through memory, again and again, until killed (another process's working set)."""
    import numpy as np

    a = np.ones(mb * 2**20 // 8)
    while True:
        a += 1.0


def _gaps(role: str, sizes, gaps, churn_mb: int, pairs: int, spin: bool = False, decoded: bool = False) -> None:
    streamer = (subprocess.Popen([sys.executable, "-c", f"from bench.inproc import churn; churn({churn_mb})"],
                                 cwd=ROOT) if churn_mb else None)
    try:
        print(f"{role}{' (views decoded beforehand)' if decoded else ''}: its work a tick on the thread's CPU clock, "
              f"{'spinning' if spin else 'asleep'} G ms between ticks"
              + (f", beside a process streaming {churn_mb} MB" if churn_mb else "")
              + f" (least / median of {pairs} runs; context switches a tick, voluntary + involuntary)")
        print("| n | gap [ms] | CPU ms a tick | context switches a tick |\n|---|---|---|---|")
        for n in sizes:
            for gap in gaps:
                runs = []
                for _ in range(pairs):
                    code = (f"import sys; sys.path.insert(0, {str(ROOT)!r}); from bench import inproc; "
                            f"print(*inproc._gapped({role!r}, {n}, {gap}, {spin}, {decoded}))")
                    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, check=True, capture_output=True,
                                         text=True).stdout.split()
                    runs.append(tuple(float(x) for x in out[-3:]))
                ms = sorted(r[0] for r in runs)
                best = min(runs)
                print(f"| {n} | {gap:g} | {ms[0]:.3f} / {statistics.median(ms):.3f} | {best[1]:.2f} + {best[2]:.2f} |")
    finally:
        if streamer is not None:
            streamer.kill()
            streamer.wait()


def _supervisor(n: int, recording: str) -> float:
    import time

    try:
        from fleet.analysis.reading import iter_messages
    except ImportError:  # a revision from before the readers had a module of their own
        from fleet.analysis.recording import iter_messages
    from fleet.config_io import load_experiment
    from fleet.run.progress import Progress
    from fleet.view.scan import scan_number
    from fleet.view.viewer import Viewer, spec_for

    folder = Path(recording).parent
    exp = load_experiment(folder / "experiment.yaml")
    msgs = [(topic, data) for topic, _log, data in iter_messages(recording)  # in the order they were written
            if topic.rsplit("/", 1)[-1] in ("truth", "view", "pose")]
    run = msgs[0][0].split("/")[1]
    prog = Progress(exp, run)
    prog.tolerances  # measured before the clock starts, as the supervisor does while processes start
    shared = getattr(prog, "sample_series", None)
    viewer = Viewer(spec_for(exp, shared) if shared is not None else spec_for(exp), None, 0,
                    sink=lambda i, b, ns: None)
    latest: dict = {}
    prog.estimates = viewer.estimates = lambda t=None: dict(latest)  # the observer's rings, newest
    ticks = len({scan_number(d) for k, d in msgs if k.endswith("/truth")})
    t0 = time.process_time()
    for key, data in msgs:
        p = prog.parsed(key)
        if p is None:
            continue
        if p.topic == "truth":  # as Observer._drain: progress, then the viewer
            t = scan_number(data)
            prog.on_message(key, data)
            viewer.on_truth(p.robot, data, round(t * 1e9))
        else:
            latest[p.robot] = (key, p.topic, data)
    return (time.process_time() - t0) / ticks * 1000


def _lonely():
    import zenoh

    conf = zenoh.Config()
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("listen/endpoints", "[]")
    return conf


def _recording(n: int, folder: Path) -> str:
    import yaml

    from bench.common import config

    cfg = config(n, "complete", "lockstep", 20.0, True, 401, "view")
    path = folder / "exp.yaml"
    path.write_text(yaml.safe_dump(cfg))
    out = folder / f"run{n}"
    subprocess.run([sys.executable, "-m", "fleet", "run", str(path), "--out", str(out)], cwd=ROOT, check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return str(out / "run.mcap")


def _measure(root: Path, role: str, n: int, recording: str | None) -> float:
    """One measurement in a fresh process that imports the code under root."""
    code = (f"import sys; sys.path.insert(0, {str(root)!r}); sys.path.insert(1, {str(ROOT)!r}); "
            f"import importlib.util as u; s = u.spec_from_file_location('inproc', {str(Path(__file__))!r}); "
            f"m = u.module_from_spec(s); s.loader.exec_module(m); "
            f"print(m._{role}({n}{', ' + repr(recording) if recording else ''}))")
    out = subprocess.run([sys.executable, "-c", code], cwd=root, check=True, capture_output=True, text=True)
    return float(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("role", choices=["tracker", "agent", "supervisor", "arith"])
    ap.add_argument("--n", type=int, nargs="+", default=[5, 50])
    ap.add_argument("--against", help="a git revision to measure interleaved with the working tree")
    ap.add_argument("--pairs", type=int, default=3)
    ap.add_argument("--gaps", type=float, nargs="+", help="agent, tracker: asleep this many ms between ticks")
    ap.add_argument("--churn-mb", type=int, default=0, help="with --gaps: a process streaming this many MB beside")
    ap.add_argument("--spin", action="store_true", help="with --gaps: spin through the gap instead of sleeping")
    ap.add_argument("--decoded", action="store_true", help="with --gaps, agent: its views decoded beforehand")
    args = ap.parse_args(argv)
    if args.decoded and (not args.gaps or args.role != "agent"):
        ap.error("--decoded: with --gaps, for the agent")
    if args.gaps:
        if args.role == "supervisor":
            ap.error("--gaps: agent, tracker or arith")
        _gaps(args.role, args.n, args.gaps, args.churn_mb, args.pairs, args.spin, args.decoded)
        return 0
    if args.role == "arith":
        ap.error("arith: only with --gaps")
    with tempfile.TemporaryDirectory(prefix="fleet-inproc-") as tmp:
        trees = [("now", ROOT)]
        if args.against:
            old = Path(tmp) / "old"
            subprocess.run(["git", "worktree", "add", "--detach", "-q", str(old), args.against], cwd=ROOT, check=True)
            trees.insert(0, (args.against, old))
        try:
            # the least of the runs leads: on a shared VM interference only ever adds CPU time
            print(f"{args.role}: CPU ms a tick in process, least / median of {args.pairs} runs [each run]")
            for n in args.n:
                rec = _recording(n, Path(tmp)) if args.role == "supervisor" else None
                got: dict[str, list[float]] = {name: [] for name, _ in trees}
                for _ in range(args.pairs):
                    for name, root in trees:
                        got[name].append(_measure(root, args.role, n, rec))
                row = "  ".join(f"{name}: {min(v):.3f} / {statistics.median(v):.3f} [{', '.join(f'{x:.3f}' for x in v)}]"
                                for name, v in got.items())
                print(f"  n = {n:3d}  {row}")
        finally:
            if args.against:
                subprocess.run(["git", "worktree", "remove", "--force", str(old)], cwd=ROOT, check=False)
    return 0


if __name__ == "__main__":
    sys.exit(main())
