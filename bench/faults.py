"""Random faults against real runs: python -m bench.faults [--schedules N] [--seed S].

Each schedule runs a real `fleet run` (router, tracker, one agent process per robot,
supervisor) and, at seeded random wall times after all are alive, SIGKILLs agents or
SIGSTOPs them for a while and SIGCONTs them, and one schedule in three SIGKILLs the router
(the supervisor restarts it). Cutting a robot host's link in a network namespace is
tests/integration/test_lan.py's (it needs root); it is not in these schedules. After the run it checks the invariants of
fleet.analysis.invariants against the recording and the run folder:

- complete: every tick the tracker ran is in the recording, or (realtime through a router
  outage) the verdict fails saying how many it lacks;
- motion: no robot moved without a valid command of its own younger than the watchdog;
- determinism (lockstep): the truth equals the fault-free run's up to the first tick some
  robot had no answer for (a stall shorter than clock.tick_timeout_s is no fault to lockstep);
- counted: a killed agent is in `died` and the verdict failed; a robot stopped past the
  watchdog is in the watchdog stops or its link gap; a killed router in router_restarts;
- clean: no process of the run is left and the secrets are gone.

tests/integration/test_faults.py runs a short fixed version of this in the suite.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import yaml

from fleet.analysis import invariants as inv
from fleet.config_io import parse_experiment

ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Fault:
    at_s: float  # wall seconds after every process is alive
    action: str  # kill | stop
    target: str  # a child's name in pids.json, e.g. agent-r2
    hold_s: float = 0.0  # stop: how long before SIGCONT


def schedule(seed: int, robots: list[str], span_s: float, count: int = 3) -> list[Fault]:
    """count faults on distinct agents at seeded random times within span_s (wall seconds):
    stops of 0.2-3 s, at most one kill; and one schedule in three kills the router (the
    supervisor restarts it)."""
    rng = random.Random(seed)
    targets = rng.sample(robots, min(count, len(robots)))
    out = []
    for k, rid in enumerate(targets):
        action = "kill" if k == 0 and rng.random() < 0.5 else "stop"
        out.append(Fault(round(rng.uniform(0.1, span_s), 2), action, f"agent-{rid}",
                         round(rng.uniform(0.2, 3.0), 2) if action == "stop" else 0.0))
    if rng.random() < 1 / 3:
        out.append(Fault(round(rng.uniform(0.1, span_s), 2), "kill", "router"))
    return sorted(out, key=lambda f: f.at_s)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:  # a zombie is gone for our purposes
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def _mentioning(text: str) -> list[int]:
    """Live processes whose command line mentions text (a run folder: its routers' and the
    tracker's arguments name the run's secrets there)."""
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit() and int(d.name) != os.getpid():
            try:
                if text in (d / "cmdline").read_bytes().decode(errors="replace") and _alive(int(d.name)):
                    out.append(int(d.name))
            except OSError:
                continue
    return out


def run(cfg: dict, folder: Path, faults: list[Fault], timeout_s: float = 600) -> dict:
    """Run cfg with the faults applied on their schedule; the exit code, console and what was done."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder.parent / f"{folder.name}.yaml"
    path.write_text(yaml.safe_dump(cfg))
    proc = subprocess.Popen([sys.executable, "-m", "fleet", "run", str(path), "--out", str(folder)], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines: list[str] = []
    alive = threading.Event()

    def read():
        for line in proc.stdout:
            lines.append(line)
            if "are alive" in line:
                alive.set()

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    done = []
    try:
        if faults and alive.wait(120):
            pids = json.loads((folder / "pids.json").read_text())
            start = time.monotonic()
            pause = threading.Event()  # the schedule's clock, not a synchronisation
            for f in faults:
                pause.wait(max(0.0, start + f.at_s - time.monotonic()))
                pid = pids.get(f.target)
                if pid is None or proc.poll() is not None:
                    continue
                try:
                    if f.action == "kill":
                        os.kill(pid, signal.SIGKILL)
                    else:
                        os.kill(pid, signal.SIGSTOP)
                        pause.wait(f.hold_s)
                        os.kill(pid, signal.SIGCONT)
                except ProcessLookupError:
                    continue
                done.append(f)
        proc.wait(timeout_s)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        reader.join(10)
    return {"code": proc.returncode, "out": "".join(lines), "folder": folder, "done": done}


def check(r: dict, exp, reference: inv.Motion | None = None) -> dict[str, tuple[bool, str]]:
    """Each invariant: (held, what was seen)."""
    folder: Path = r["folder"]
    out: dict[str, tuple[bool, str]] = {}
    s = json.loads((folder / "summary.json").read_text())
    m = inv.read_motion(folder / "run.mcap")
    ran = s.get("ticks_run") or 0
    lost = inv.missing_ticks(m, ran)
    # a realtime run steps on through a router outage: then the verdict must say what is lacking
    said = any(f.startswith(f"the recording misses {len(lost)} of the {ran} ticks") for f in s["failures"])
    out["complete"] = (ran > 0 and (not lost or (said and not s["passed"])),
                       f"{ran - len(lost)} of {ran} ticks recorded" + (", and the verdict says so" if lost and said else ""))
    bad = inv.unsanctioned_motion(m, exp)
    out["motion"] = (not bad, f"{len(bad)} truth samples moved without a command" + (f", first {bad[0]}" if bad else ""))
    if reference is not None:
        ids = exp.robots.id_list()
        opened = inv.open_ticks(m, ids)
        until = (opened[0] + 1) / exp.tracker.pose_hz if opened else float("inf")
        part = inv.first_divergence(m, reference)
        out["determinism"] = (part is None or part > until - 1e-9,
                              f"parts at t = {part} s, first open tick at t = {until:g} s" if part is not None
                              else "equal to the fault-free run everywhere")
    killed = {f.target for f in r["done"] if f.action == "kill" and f.target != "router"}
    long_stops = {f.target for f in r["done"] if f.action == "stop" and f.hold_s > 1.0}
    died = set(s.get("died", {}))
    told = killed <= died and (not killed or (r["code"] == 1 and not s["passed"]))
    stopped = s["tracker_counts"].get("watchdog_stops", 0) + len(s.get("link_gaps_s", {}))
    if exp.clock.mode == "realtime" and long_stops:
        told = told and stopped >= 1
    if any(f.target == "router" for f in r["done"]):
        told = told and s.get("router_restarts", 0) >= 1
    out["counted"] = (told, f"killed {sorted(killed)}, died {sorted(died)}, exit {r['code']}, "
                            f"watchdog stops + gaps {stopped}, router restarts {s.get('router_restarts', 0)}")
    pids = json.loads((folder / "pids.json").read_text()) if (folder / "pids.json").exists() else {}
    left = [name for name, pid in pids.items() if _alive(pid)]
    left += [f"pid {pid}" for pid in _mentioning(str(folder)) if pid not in pids.values()]  # restarted ones too
    out["clean"] = (not left and not (folder / "secrets").exists(),
                    f"left {left}" + (", secrets remain" if (folder / "secrets").exists() else ""))
    return out


def experiment(mode: str, seed: int = 1, duration_s: float = 20.0) -> dict:
    """Five robots, Fig. 8's law on a complete graph, the default tracker's noise."""
    return {"name": f"faults-{mode}", "seed": seed, "duration_s": duration_s,
            "robots": {"count": 5, "random": {"area": [-1.5, 1.5, -1.5, 1.5], "min_separation": 0.5}},
            "topology": "complete", "law": {"name": "circular-vision", "kappa": 0.05, "omega0": 0.2},
            "safety": {"enabled": True}, "criterion": {"kind": "none"},
            "clock": {"mode": mode}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--schedules", type=int, default=5, help="seeded schedules per clock mode")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", type=Path, default=Path("/tmp") / f"fleet-faults-{os.getpid()}")
    args = ap.parse_args()
    from bench.run import table

    rows, held = [], {}
    for mode in ("lockstep", "realtime"):
        # lockstep runs several times faster than real time: long enough for the schedule to land
        cfg = experiment(mode, duration_s=60.0 if mode == "lockstep" else 20.0)
        exp = parse_experiment(cfg)
        ref = None
        if mode == "lockstep":
            base = run(cfg, args.out / f"{mode}-reference", [])
            ref = inv.read_motion(base["folder"] / "run.mcap")
        for k in range(args.schedules):
            faults = schedule(args.seed + k, exp.robots.id_list(), 8.0)
            r = run(cfg, args.out / f"{mode}-{k}", faults)
            res = check(r, exp, ref)
            for name, (ok, _) in res.items():
                held.setdefault((mode, name), [0, 0])[0] += ok
                held[(mode, name)][1] += 1
            rows.append((mode, args.seed + k, "; ".join(f"{f.action} {f.target} at {f.at_s:g} s"
                                                        + (f" for {f.hold_s:g} s" if f.action == "stop" else "")
                                                        for f in r["done"]),
                         " ".join(f"{n}:{'ok' if ok else 'NO'}" for n, (ok, _) in res.items())))
            print("  " + " | ".join(map(str, rows[-1])), flush=True)
            for name, (ok, what) in res.items():
                if not ok:
                    print(f"    {name}: {what}", flush=True)
    table("fault schedules (fleet run on loopback, 5 robots, 20 s)", ["clock", "seed", "faults", "invariants"], rows)
    table("invariants held", ["clock", "invariant", "held / schedules"],
          [(mode, name, f"{a} / {b}") for (mode, name), (a, b) in held.items()])


if __name__ == "__main__":
    main()
