"""The hot path's performance table: python -m bench.perf [--quick] [--largest]. Real fleet runs.

Each row runs the real `fleet run` (router, tracker, one agent process per robot, supervisor,
recorder) on loopback and reads what happened from the run's own files: the receipt wall time
of every clock tick and command (`/fleet/receipts`), the tracker's counts in summary.json, and
the supervisor's "alive" line. Beside it, in the same session, the middleware's ceiling: a
minimal lockstep loop written directly on zenoh-python (a tracker process publishes 3 messages
per robot, waits for one reply per robot) and one publisher to one subscriber, both through a
router. Networked figures are reported as a fraction of that ceiling.
"""

from __future__ import annotations

import argparse
import json
import platform
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import yaml

from bench.common import ROOT, TICKS, _router, config, loop
from bench.run import table
from fleet.analysis.reading import iter_received
from fleet.run import host_cpu



class Steal:
    """The hypervisor's steal time (/proc/stat) while a run goes, sampled each second: the
    share of the machine's CPU time that this VM did not get, mean and worst second, in %.
    A realtime run's late answers come in the seconds when it is high (docs/benchmarks.md)."""

    def __init__(self):
        self.shares: list[float] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._sample, daemon=True)
        self._thread.start()

    @staticmethod
    def _read() -> tuple[int, int]:
        f = host_cpu.snapshot() or (0,) * 8  # no /proc/stat: no steal to report
        return f[7], sum(f)  # steal, all (user nice system idle iowait irq softirq steal)

    def _sample(self) -> None:
        last = self._read()
        while not self._stop.wait(1.0):  # a sampling period, not a synchronisation
            now = self._read()
            if now[1] > last[1]:
                self.shares.append(100.0 * (now[0] - last[0]) / (now[1] - last[1]))
            last = now

    def stop(self) -> tuple[float, float]:
        self._stop.set()
        self._thread.join()
        return (float(np.mean(self.shares)), float(np.max(self.shares))) if self.shares else (0.0, 0.0)


def fleet_run(cfg: dict, timeout: float = 1800, keep: Path | None = None) -> dict:
    """Run it; return wall time to all-alive, tick rate, the tracker's counts, pose->cmd latencies.
    keep: copy the run's folder (recording, logs, summary) there, to read what happened."""
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "exp.yaml"
        path.write_text(yaml.safe_dump(cfg))
        t0 = time.time()  # wall clock: the recording's receipt stamps are on it too
        proc = subprocess.Popen([sys.executable, "-m", "fleet", "run", str(path), "--out", str(Path(d) / "run")],
                                cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        alive_s = verdict_at = None
        lines = []
        steal = Steal()
        for line in proc.stdout:
            lines.append(line)
            if alive_s is None and "agents and the tracker are alive" in line:
                alive_s = time.time() - t0
            if line.startswith("verdict"):
                verdict_at = time.time()
        proc.wait(timeout)
        steal_mean, steal_max = steal.stop()
        folder = Path(d) / "run"
        if keep is not None:
            shutil.copytree(folder, keep, dirs_exist_ok=True)
        if not (folder / "summary.json").exists():
            return {"failed": "".join(lines[-5:]).strip()}
        s = json.loads((folder / "summary.json").read_text())
        clock, pose, lat = [], {}, []
        for topic, _sim, wall, data in iter_received(folder / "run.mcap"):
            parts = topic.split("/")
            if wall is None:
                continue
            if parts[-1] == "clock":
                clock.append(wall)
            elif len(parts) == 5 and parts[4] in ("pose", "cmd"):
                key = (parts[3], json.loads(data)["seq"])
                if parts[4] == "pose":
                    pose.setdefault(key, wall)
                elif key in pose:
                    lat.append((wall - pose[key]) / 1e6)
    tc = s["tracker_counts"]
    ticks = tc.get("ticks", 0)
    span = (clock[-1] - clock[0]) / 1e9 if len(clock) > 1 else float("nan")
    n = cfg["robots"]["count"]
    expected = n * max(ticks - 1, 1)
    alive_at = t0 + (alive_s or 0.0)
    end_s = verdict_at - clock[-1] / 1e9 if verdict_at and clock else float("nan")
    e2e = ticks / (verdict_at - alive_at) if verdict_at and alive_s else float("nan")
    return {"alive_s": alive_s, "rate": (len(clock) - 1) / span, "ticks": ticks, "passed": s["passed"],
            "end_s": end_s, "e2e_rate": e2e, "ticks_run": s.get("ticks_run"), "ticks_recorded": s.get("ticks_recorded"),
            "failures": s.get("failures", []),
            "missing": tc.get("cmd_missing", 0), "late": tc.get("cmd_late", 0) + tc.get("cmd_stale", 0),
            "missing_pct": 100.0 * tc.get("cmd_missing", 0) / expected,
            "late_pct": 100.0 * (tc.get("cmd_late", 0) + tc.get("cmd_stale", 0)) / expected,
            "overrun": tc.get("ticks_overrun", 0), "lag_max": tc.get("lag_ms_max", 0) / 1000, "lat": np.array(lat), "reason": s.get("reason"),
            "steal_mean_pct": steal_mean, "steal_max_pct": steal_max}


def bare_loop(n: int, how: str = "callback", ticks: int = 2000, ep: str | None = None) -> tuple[float, float]:
    """(ticks/s, p50 tick [ms]) of the bare lockstep loop on zenoh-python: a tracker process
    publishes 3 messages a robot, n agent processes answer (how: callback | queue | recv)."""
    router = None
    if ep is None:
        router, ep = _router()
    try:
        agents = [loop("agent", ep, i, how) for i in range(n)]
        for a in agents:
            a.stdout.readline()
        out = subprocess.run([sys.executable, "-m", "bench.loop.tracker", ep, str(n), str(ticks)], capture_output=True,
                             text=True, timeout=600, cwd=ROOT).stdout.split()
        for a in agents:
            a.stdin.close()
            a.wait(10)
        return float(out[0]), float(out[1]) * 1e3
    finally:
        if router is not None:
            router.stdin.close()
            router.wait(10)


def ceiling(n: int = 5, ticks: int = 2000) -> tuple[float, float, float]:
    """(lockstep ticks/s, p50 tick [ms], pub->sub msg/s) of bare zenoh-python through a router."""
    router, ep = _router()
    try:
        rate, p50 = bare_loop(n, "callback", ticks, ep)
        count = 200_000
        sub = loop("throughput", ep, count, "sub")
        sub.stdout.readline()
        pub = loop("throughput", ep, count, "pub")
        sub.stdin.write("go\n")
        sub.stdin.flush()
        tput = float(sub.stdout.readline())
        pub.stdin.close()
        pub.wait(30)
        sub.wait(30)
        return rate, p50, tput
    finally:
        router.stdin.close()
        router.wait(10)


def sim_rate(n: int = 50, seconds: float = 20.0, batch: int = 1, integrator: str = "rk4") -> float:
    """fleet sim: agent-steps (robots x steps x experiments) per second of wall time, ``batch``
    seeds of the experiment run as one array program (fleet.sim.simulate_batch)."""
    from fleet.config_io import parse_experiment
    from fleet.sim import simulate_batch

    exps = []
    for seed in range(batch):
        cfg = config(n, "complete", "lockstep", 20.0, False)
        cfg.update(duration_s=seconds, seed=seed + 1, integrator=integrator)
        exps.append(parse_experiment(cfg))
    t0 = time.perf_counter()
    r = simulate_batch(exps)
    return batch * n * r[0].counts["steps"] / (time.perf_counter() - t0)


def auto_transport(cfg: dict) -> str:
    from fleet.config_io import parse_experiment

    return parse_experiment(cfg).transport()


def missed_pct(r: dict) -> float:
    """Commands that missed their tick (a robot steered by an older one), % of robots x ticks;
    a late answer was missing at its tick, and is counted there."""
    return r["missing_pct"]


def costs(runs: int = 3) -> None:
    """What the same work costs in a run: lockstep n = 5 and 50 beside the bare loop in the same
    window, an agent's CPU a tick at n = 50 beside the bare agent's, and the realtime cases
    (robot-ticks with no command in time, and ticks that overran) at n = 50 20 Hz (``runs``
    runs), n = 50 30 Hz, n = 100 10 Hz and n = 20 50 Hz; complete graphs, noise on, transport auto."""
    from bench.roles import bare, fleet

    rows = []

    def row(case, figure, target, met):
        rows.append((case, figure, target, "" if met is None else "yes" if met else "NO"))
        print("  " + " | ".join(rows[-1]), flush=True)

    b5, b50 = bare_loop(5, "callback", 2000)[0], bare_loop(50, "callback", 400)[0]
    for n, b, want, share in ((5, b5, 300, 0.2), (50, b50, 45, 0.32)):
        r = fleet_run(config(n, "complete", "lockstep", 20.0, True, transport="auto"))
        if "failed" in r:
            row(f"lockstep n = {n}", "failed: " + r["failed"][-80:], "", False)
            continue
        row(f"lockstep n = {n}, ticks/s (bare loop {b:.0f})", f"{r['rate']:.1f} = {r['rate'] / b:.2f} of bare",
            f">= {want} and >= {share} of bare", r["rate"] >= want and r["rate"] >= share * b)
    mine, theirs = fleet(50, 401)["each agent"], bare(50, 401)["each agent"]
    row("agent CPU a tick, n = 50 [ms]", f"{mine:.2f} = {mine / theirs:.1f}x the bare agent ({theirs:.3f})", "<= 2.2x",
        mine <= 2.2 * theirs)
    for n, hz, k in ((50, 20.0, runs), (50, 30.0, 1), (100, 10.0, 1), (20, 50.0, 1)):
        figs, met = [], True
        for seed in range(1, k + 1):
            r = fleet_run({**config(n, "complete", "realtime", hz, True, transport="auto"), "seed": seed})
            if "failed" in r:
                figs.append("failed")
                met = False
                continue
            over = 100.0 * r["overrun"] / max(1, r["ticks"])
            figs.append(f"{r['missing_pct']:.2f} % ({over:.2f} % overrun, steal {r['steal_mean_pct']:.0f} %)")
            met &= r["missing_pct"] < 1.0
        row(f"realtime n = {n}, {hz:g} Hz, robot-ticks with no command in time", ", ".join(figs), "< 1 % in every run",
            met)
        # the floor under it: the same processes doing fleet's work on the same clock, none of its nodes
        b = bare(n, TICKS, work=True, hz=hz)
        row(f"  the bare loop doing the same work, n = {n}, {hz:g} Hz", f"{b['missed %']:.2f} % (late {b['late %']:.2f} %)",
            "", None)
    table("the same work in a run (fleet run on loopback, the bare loop in the same window)",
          ["case", "figure", "target", "met"], rows)


def targets(runs: int = 5) -> None:
    """The hot path's table: the bare loops (callback, hand-off, FIFO) beside fleet's cases."""
    bare = {(n, how): bare_loop(n, how, 2000 if n == 5 else 400) for n in (5, 50) for how in ("callback", "queue", "recv")}
    table("bare lockstep loop on zenoh-python through a router (same run)", ["agents", "answer from", "ticks/s", "p50 tick [ms]"],
          [(n, how, f"{r:.0f}", f"{p:.2f}") for (n, how), (r, p) in bare.items()])
    rows = []

    def row(case, figure, target, met):
        rows.append((case, figure, target, "yes" if met else "NO"))
        print("  " + " | ".join(rows[-1]), flush=True)

    b5, b50 = bare[(5, "callback")][0], bare[(50, "callback")][0]

    def failed(r, case, target):
        if "failed" in r:
            row(case, "failed: " + r["failed"][-80:], target, False)
        return "failed" in r

    r = fleet_run(config(5, "complete", "lockstep", 20.0, True))
    end5 = r.get("end_s", float("nan"))
    failed(r, "lockstep n = 5", "") or row("lockstep n = 5, complete, noise on, alive -> summary",
        f"{r['e2e_rate']:.0f} ticks/s ({100 * r['e2e_rate'] / b5:.0f} % of {b5:.0f}); tick rate {r['rate']:.0f}",
        ">= 400 and >= 40 %", r["e2e_rate"] >= 400 and r["e2e_rate"] >= 0.4 * b5)
    cfg = config(50, "complete", "lockstep", 20.0, True, transport="auto")
    r = fleet_run(cfg)
    end50 = r.get("end_s", float("nan"))
    failed(r, "lockstep n = 50", "") or row(f"lockstep n = 50, complete, auto ({auto_transport(cfg)})",
        f"{r['rate']:.1f} ticks/s ({100 * r['rate'] / b50:.0f} % of {b50:.0f})", ">= 50 % of the bare loop",
        r["rate"] >= 0.5 * b50)
    cfg = config(50, "complete", "realtime", 20.0, True, transport="auto")
    r = fleet_run(cfg)
    complete = r.get("ticks_run") == r.get("ticks_recorded")
    failed(r, "realtime n = 50", "") or row(f"realtime n = 50, complete, 20 Hz, auto ({auto_transport(cfg)})",
        f"missed {missed_pct(r):.2f} %, late {r['late_pct']:.2f} %, recorded {r.get('ticks_recorded')} of "
        f"{r.get('ticks_run')} ticks, lag {r.get('lag_max', 0):.2f} s", "< 1 % missed or late, recording complete",
        missed_pct(r) < 1 and complete)
    worst = []
    for k in range(runs):
        r = fleet_run({**config(20, "complete", "realtime", 30.0, True, transport="auto"), "seed": k + 1})
        worst.append(missed_pct(r) if "failed" not in r else float("inf"))
    row(f"realtime n = 20, complete, 30 Hz, {runs} runs", "missed " + ", ".join(f"{w:.2f}" for w in worst) + " %",
        "< 1 % in every run", max(worst) < 1)
    recorder_rows(row, (20.0,))
    row("end of a run: last tick -> summary on screen", f"n = 5: {end5:.2f} s, n = 50: {end50:.2f} s", "small", True)
    table("the hot path's targets (fleet run on loopback, bare loops above in the same run)",
          ["case", "figure", "target", "met"], rows)


def realtime_rows(runs: int = 5, keep: Path | None = None, only: str | None = None) -> None:
    """The realtime targets: n = 50 at 20 Hz (complete, noise on, auto), and n = 10 at
    20 Hz with the safety filter on for 240 s (configs/safety/dense10.yaml: Scarab bodies drawn
    into 2 x 2 m, the default tracker), each `runs` times (seeds 1..runs), every run's missed
    and late share of its robot-ticks and whether its recording holds every tick; before each
    n = 50 run, the bare loop doing fleet's work on the same clock (bench.roles.bare, hz)."""
    from bench.roles import bare

    rows = []
    cases = [("realtime n = 50, complete, 20 Hz, auto", config(50, "complete", "realtime", 20.0, True,
                                                              transport="auto"), "< 1 % missed or late, recording complete", 1.0),
             ("realtime n = 10, dense10 (2 x 2 m start, safety on), 20 Hz, 240 s", {
                 **yaml.safe_load((ROOT / "configs" / "safety" / "dense10.yaml").read_text()), "duration_s": 240.0,
                 "clock": {"mode": "realtime"}, "noise": {"enabled": True}}, "< 0.5 % missed or late in every run", 0.5)]
    for case, cfg, target, limit in cases:
        if only is not None and only not in case:
            continue
        figures, met, bare_figures = [], True, []
        for k in range(runs):
            if cfg["robots"]["count"] == 50:  # the bare loop doing fleet's work on the same clock, beside each run
                b = bare(50, 400, work=True, hz=20.0)
                bare_figures.append(f"{b['missed %']:.2f}+{b['late %']:.2f}")
                print(f"  bare + work, realtime n = 50, 20 Hz, run {k + 1}: missed + late {bare_figures[-1]} %", flush=True)
            r = fleet_run({**cfg, "seed": k + 1},
                          keep=None if keep is None else keep / f"{cfg['name']}-n{cfg['robots']['count']}-seed{k + 1}")
            if "failed" in r:
                figures.append("failed")
                met = False
                continue
            bad = missed_pct(r) + r["late_pct"]
            whole = r.get("ticks_run") == r.get("ticks_recorded")
            met &= bad < limit and whole
            figures.append(f"{missed_pct(r):.2f}+{r['late_pct']:.2f}{'' if whole else ' (recording short)'} "
                           f"(steal {r['steal_mean_pct']:.0f} %, worst second {r['steal_max_pct']:.0f} %)")
            print(f"  {case}, run {k + 1}: missed + late {figures[-1]} %", flush=True)
        rows.append((case, "missed + late %: " + ", ".join(figures), target, "yes" if met else "NO"))
        if bare_figures:
            rows.append(("the same, bare + work (bench.roles: fleet's work in each role, none of its nodes)",
                         "missed + late %: " + ", ".join(bare_figures), "", ""))
    table(f"the realtime targets ({runs} runs each; fleet run on loopback)", ["case", "figure", "target", "met"],
          rows)


def recorder_rows(row, rates) -> None:
    """The recorder's target: every tick in the recording of a run that keeps real time.
    At 20 Hz, n = 50 on keys does not keep real time on 2 cores; the lower rates say whether
    the recorder keeps up when the run does."""
    for hz in rates:
        r = fleet_run(config(50, "complete", "realtime", hz, True, transport="keys"))
        case = f"recorder, realtime n = 50, keys, {hz:g} Hz"
        if "failed" in r:
            row(case, "failed: " + r["failed"][-80:], "", False)
            continue
        kept = not any("real time" in f for f in r.get("failures", []))
        row(case, f"recorded {r.get('ticks_recorded')} of {r.get('ticks_run')} ticks; {'kept' if kept else 'lost'} "
            f"real time (missed {missed_pct(r):.2f} %, lag {r.get('lag_max', 0):.2f} s)",
            "0 missing in every run that keeps real time", r.get("ticks_run") == r.get("ticks_recorded"))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="skip the 50-robot realtime and lockstep runs")
    ap.add_argument("--largest", nargs="*", type=int, metavar="N", help="also try lockstep ring runs of these sizes")
    ap.add_argument("--cases", action="store_true", help="also the table of the networked cases (after the targets)")
    ap.add_argument("--runs", type=int, default=5, help="realtime n = 20 runs in the targets table")
    ap.add_argument("--recorder", action="store_true",
                    help="only the recorder's rows: n = 50 on keys at 20, 10 and 5 Hz")
    ap.add_argument("--realtime", action="store_true",
                    help="only the realtime rows: n = 50 at 20 Hz and n = 10 with safety for 240 s, --runs each")
    ap.add_argument("--keep", metavar="DIR", help="--realtime: keep each run's folder under DIR")
    ap.add_argument("--only", metavar="TEXT", help="--realtime: only the cases whose name holds TEXT (e.g. dense10)")
    ap.add_argument("--costs", action="store_true",
                    help="only the table of what the same work costs in a run (lockstep beside the bare loop, "
                         "the agent's CPU beside the bare agent's, the realtime cases)")
    ap.add_argument("--roles", action="store_true",
                    help="only the table of CPU a tick by role beside the bare loop's, n = 5, 20, 50")
    args = ap.parse_args()
    import os

    print(f"machine: {platform.machine()}, {platform.system()} {platform.release()}, "
          f"python {platform.python_version()}, {os.cpu_count()} cores")
    from bench.roles import roles_table

    if args.roles:
        roles_table()
        return
    if args.costs:
        costs(min(args.runs, 3))
        return
    if args.realtime:
        realtime_rows(args.runs, Path(args.keep) if args.keep else None, args.only)
        return
    if args.recorder:
        rows = []

        def row(case, figure, target, met):
            rows.append((case, figure, target, "yes" if met else "NO"))
            print("  " + " | ".join(rows[-1]), flush=True)

        recorder_rows(row, (20.0, 10.0, 5.0))
        table("the recorder at n = 50, keys (fleet run on loopback)", ["case", "figure", "target", "met"], rows)
        return
    roles_table((5, 20) if args.quick else (5, 20, 50))
    targets(args.runs)
    if not args.cases:
        return
    rate, p50, tput = ceiling()
    table("zenoh-python ceiling through a router (same session)", ["what", "figure"],
          [("5-robot lockstep loop, ticks/s", f"{rate:.0f}"), ("its p50 tick [ms]", f"{p50:.2f}"),
           ("1 publisher -> 1 subscriber, msg/s", f"{tput:.0f}")])
    rows = []

    def realtime(n, graph, hz, transport="keys"):
        r = fleet_run(config(n, graph, "realtime", hz, True, transport=transport))
        name = f"realtime, n = {n}, {graph}, {hz:g} Hz" + (", views" if transport == "view" else "")
        if "failed" in r:
            return (name, "failed: " + r["failed"][-60:], "", "")
        return (name, f"{r['rate']:.1f} Hz achieved",
                f"missing {r['missing_pct']:.1f} %, late {r['late_pct']:.1f} % of {r['ticks'] - 1} x n commands, "
                f"{r['overrun']} overruns",
                f"alive in {r['alive_s']:.1f} s")

    def lockstep(n, graph, noise, transport="keys"):
        r = fleet_run(config(n, graph, "lockstep", 20.0, noise, transport=transport))
        name = f"lockstep, n = {n}, {graph}, noise {'on' if noise else 'off'}" + (", views" if transport == "view" else "")
        if "failed" in r:
            return (name, "failed", "", "")
        frac = f"{100 * r['rate'] / rate:.0f} % of the bare loop" if n == 5 else ""
        return (name, f"{r['rate']:.1f} ticks/s", frac,
                f"alive in {r['alive_s']:.1f} s")

    cases = [lambda: realtime(20, "complete", 20.0), lambda: realtime(20, "complete", 20.0, "view"),
             lambda: realtime(20, "complete", 30.0), lambda: realtime(20, "complete", 30.0, "view"),
             lambda: lockstep(5, "complete", False), lambda: lockstep(5, "complete", True),
             lambda: lockstep(5, "complete", True, "view")]
    if not args.quick:
        cases = [lambda: realtime(50, "complete", 20.0), lambda: realtime(50, "complete", 20.0, "view")] + cases + [
            lambda: realtime(50, "ring", 30.0), lambda: lockstep(50, "complete", True),
            lambda: lockstep(50, "complete", True, "view"), lambda: lockstep(50, "ring", True)]
    for case in cases:
        rows.append(case())
        print("  " + " | ".join(rows[-1]), flush=True)
    r = fleet_run(config(10, "complete", "realtime", 20.0, True))
    lat = r.get("lat", np.array([]))
    if len(lat):
        rows.append(("pose -> command, realtime n = 10, 20 Hz", f"p50 {np.percentile(lat, 50):.1f} ms",
                     f"p99 {np.percentile(lat, 99):.1f} ms", f"{p50:.2f} ms bare loop tick"))
    rows.append(("fleet sim, agent-steps/s, n = 50", f"{sim_rate():.0f}", "one experiment, rk4", ""))
    for n, b, integ in ((50, 16, "rk4"), (50, 16, "zoh"), (50, 64, "zoh"), (5, 512, "rk4"), (5, 512, "zoh")):
        rows.append((f"fleet sim, agent-steps/s, n = {n}", f"{sim_rate(n, 20.0, b, integ):.0f}",
                     f"{b} seeds as one batch, {integ}", ""))
    for n in args.largest or []:
        r = fleet_run(config(n, "ring", "lockstep", 20.0, True, ticks=101), timeout=3600)
        done = "failed" not in r and r["ticks"] >= 101
        rows.append((f"lockstep ring n = {n}, 101 ticks", f"completes, {r['rate']:.2f} ticks/s" if done else "fails",
                     f"missing {r['missing']} of {n * 100} commands" if done else r.get("failed", "")[:60],
                     f"alive in {r.get('alive_s') or 0:.1f} s"))
    table("the networked cases (401 ticks each, fleet run on loopback)", ["case", "figure", "detail", "start-up"], rows)


if __name__ == "__main__":
    main()
