"""A long realtime run, sampled every minute: python -m bench.hour [--minutes 60] [--n 10] [--live].

Runs one real `fleet run` (n robots, Fig. 8's law on a complete graph, the safety filter, the
default tracker's noise, realtime at x1) for the given minutes; with --live a Foxglove
WebSocket client stays subscribed to /tf and /scene for the whole run. Every minute it
samples each process of the run (RSS, open files, threads from /proc), the recording's size,
and from the progress line the tracker's lag behind the wall clock and the commands missed so
far. At the end it times `fleet analyze` on the file (with plots), writes the samples as JSON
and a plot, and prints a table and the hour's checks: memory growth from minute 5 to the
end under 5 % in every process, the recording's size linear in time, lag and missed commands
no worse in the last 10 minutes than in the first 10.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import re
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
PROGRESS = re.compile(r"t=\s*([0-9.]+)/[0-9.]+ s\s+wall\s+([0-9.]+) s.*?missed (\d+)")
URL = re.compile(r"live view: (ws://[0-9.]+:[0-9]+)")


def proc_stats(pid: int) -> dict | None:
    try:
        status = Path(f"/proc/{pid}/status").read_text()
        fds = len(os.listdir(f"/proc/{pid}/fd"))
    except OSError:
        return None
    val = dict(line.split(":", 1) for line in status.splitlines() if ":" in line)
    return {"rss_kb": int(val["VmRSS"].split()[0]), "threads": int(val["Threads"]), "files": fds}


def viewer(url: str, stop: threading.Event, got: list) -> None:
    """A Foxglove client subscribed to /tf and /scene until stop; counts messages in got[0]."""
    import websockets

    async def go():
        async with websockets.connect(url, subprotocols=["foxglove.sdk.v1", "foxglove.websocket.v1"],
                                      max_size=None) as ws:
            subs = set()
            while not stop.is_set():
                try:
                    msg = await asyncio.wait_for(ws.recv(), 1.0)
                except asyncio.TimeoutError:
                    continue
                if isinstance(msg, str):
                    m = json.loads(msg)
                    if m.get("op") == "advertise":
                        want = [c for c in m["channels"] if c["topic"] in ("/tf", "/scene") and c["id"] not in subs]
                        if want:
                            await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                                {"id": 100 + c["id"], "channelId": c["id"]} for c in want]}))
                            subs.update(c["id"] for c in want)
                else:
                    got[0] += 1

    try:
        asyncio.run(go())
    except Exception as exc:  # noqa: BLE001 - the run goes on; the table says the viewer stopped
        got.append(f"viewer stopped: {type(exc).__name__}: {exc}")


def experiment(n: int, minutes: float) -> dict:
    return {"name": f"hour-{n}", "seed": 1, "duration_s": minutes * 60.0,
            "robots": {"count": n, "random": {"area": [-2.5, 2.5, -2.5, 2.5], "min_separation": 0.5}},
            "topology": "complete", "law": {"name": "circular-vision", "kappa": 0.05, "omega0": 0.2},
            "safety": {"enabled": True}, "criterion": {"kind": "none"},
            "clock": {"mode": "realtime"}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=60.0)
    ap.add_argument("--n", type=int, default=10)
    ap.add_argument("--live", action="store_true", help="keep a Foxglove client connected throughout")
    ap.add_argument("--every", type=float, default=60.0, help="sampling period [s]")
    ap.add_argument("--out", type=Path, default=None, help="folder for the run and the samples")
    ap.add_argument("--samples", type=Path, help="only report on the samples.json of an earlier run")
    args = ap.parse_args()
    if args.samples:
        d = json.loads(args.samples.read_text())
        args.n, args.minutes, args.live = d["n"], d["minutes"], d["live"]
        # a sample taken as the run ended (the file renamed, the supervisor analysing) is not drift
        kept = [x for x in d["samples"] if x["file_mb"] > 0 and x["sim_t"] < d["minutes"] * 60 - 1]
        report(kept, d["analyze_s"], 0, "", args.samples.parent, args)
        return
    out = (args.out or Path("/tmp") / f"fleet-hour-{os.getpid()}").absolute()
    out.mkdir(parents=True, exist_ok=True)
    cfg_path = out / "hour.yaml"
    cfg_path.write_text(yaml.safe_dump(experiment(args.n, args.minutes)))
    folder = out / "run"
    cmd = [sys.executable, "-m", "fleet", "run", str(cfg_path), "--out", str(folder)]
    if args.live:
        cmd += ["--live", "127.0.0.1:0"]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    state = {"t": 0.0, "wall": 0.0, "missed": 0, "alive": False, "url": None}
    lines: list[str] = []

    def read():
        for line in proc.stdout:
            lines.append(line)
            m = PROGRESS.search(line)
            if m:
                state.update(t=float(m[1]), wall=float(m[2]), missed=int(m[3]))
            if "are alive" in line:
                state["alive"] = True
            if line.startswith("recorded ") or line.startswith("ticks "):
                state["ended"] = True
            u = URL.search(line)
            if u:
                state["url"] = u[1]

    threading.Thread(target=read, daemon=True).start()
    stop_viewer = threading.Event()
    seen = [0]
    samples = []
    tick = threading.Event()  # the sampling clock
    start = time.monotonic()
    viewer_started = False
    while proc.poll() is None:
        if args.live and state["url"] and not viewer_started:
            threading.Thread(target=viewer, args=(state["url"], stop_viewer, seen), daemon=True).start()
            viewer_started = True
        part = folder / "run.mcap.part"
        # while the run runs: once it ends, the supervisor reads the file back (its memory
        # then is analysis, not drift) and the .part is renamed
        if state["alive"] and (folder / "pids.json").exists() and part.exists() and not state.get("ended"):
            pids = {**json.loads((folder / "pids.json").read_text()), "supervisor": proc.pid}
            s = {"minute": (time.monotonic() - start) / 60.0, "sim_t": state["t"],
                 "lag_s": max(0.0, state["wall"] - state["t"]), "missed": state["missed"],
                 "file_mb": (part.stat().st_size if part.exists() else 0) / 1e6, "viewer_msgs": seen[0],
                 "procs": {name: st for name, pid in pids.items() if (st := proc_stats(pid)) is not None}}
            samples.append(s)
            print(f"  min {s['minute']:5.1f}  sim {s['sim_t']:7.1f} s  lag {s['lag_s']:.2f} s  missed {s['missed']}  "
                  f"file {s['file_mb']:.1f} MB  supervisor RSS {s['procs'].get('supervisor', {}).get('rss_kb', 0) / 1024:.0f} MB"
                  + (f"  viewer {seen[0]}" if args.live else ""), flush=True)
        tick.wait(args.every if state["alive"] else 1.0)
    stop_viewer.set()
    t0 = time.monotonic()
    an = subprocess.run([sys.executable, "-m", "fleet", "analyze", str(folder / "run.mcap")], cwd=ROOT,
                        capture_output=True, text=True)
    analyze_s = time.monotonic() - t0
    (out / "samples.json").write_text(json.dumps({"samples": samples, "analyze_s": analyze_s, "live": args.live,
                                                  "n": args.n, "minutes": args.minutes,
                                                  "viewer": seen[1:] or "connected throughout"}, indent=1))
    report(samples, analyze_s, an.returncode, "".join(lines[-30:]), out, args)


def report(samples: list[dict], analyze_s: float, analyze_code: int, tail: str, out: Path, args) -> None:
    from bench.run import table

    print(tail)
    if len(samples) < 3:
        print("too few samples")
        return
    mins = np.array([s["minute"] for s in samples])
    names = sorted({k for s in samples for k in s["procs"]})
    rows = []
    warm = mins >= min(5.0, mins[-1] / 2)
    for name in names:
        rss = [(s["minute"], s["procs"][name]["rss_kb"]) for s in samples if name in s["procs"]]
        after = [r for m, r in rss if m >= min(5.0, mins[-1] / 2)]
        if len(after) < 2:
            continue
        growth = 100.0 * (after[-1] - after[0]) / after[0]
        files = [s["procs"][name]["files"] for s in samples if name in s["procs"]]
        threads = [s["procs"][name]["threads"] for s in samples if name in s["procs"]]
        rows.append((name, f"{after[0] / 1024:.1f}", f"{after[-1] / 1024:.1f}", f"{growth:+.1f} %",
                     f"{min(files)}-{max(files)}", f"{min(threads)}-{max(threads)}", "yes" if growth < 5 else "NO"))
    table("processes, from minute 5 to the end", ["process", "RSS at 5 [MB]", "RSS at end [MB]", "growth",
                                                   "open files", "threads", "< 5 %"], rows)
    size = np.array([s["file_mb"] for s in samples])
    fit = np.polyfit(mins[warm], size[warm], 1)
    resid = np.max(np.abs(np.polyval(fit, mins[warm]) - size[warm]))
    lag = np.array([s["lag_s"] for s in samples])
    missed = np.array([s["missed"] for s in samples], float)
    first = mins <= 10.0
    last = mins >= mins[-1] - 10.0
    rate = np.diff(missed) / np.maximum(np.diff(mins), 1e-9)  # missed commands a minute
    rate_first = float(np.mean(rate[first[1:]])) if first[1:].any() else float("nan")
    rate_last = float(np.mean(rate[last[1:]])) if last[1:].any() else float("nan")
    table("the run over time", ["check", "figure", "holds"], [
        ("recording size, linear fit", f"{fit[0]:.2f} MB/min, largest residual {resid:.2f} MB",
         "yes" if resid < 0.02 * max(size[-1], 1e-9) + 0.5 else "NO"),
        ("lag behind the wall clock, first 10 min / last 10 min", f"{lag[first].max():.2f} / {lag[last].max():.2f} s",
         "yes" if lag[last].max() <= max(lag[first].max(), 0.05) + 0.05 else "NO"),
        ("missed commands a minute, first 10 / last 10", f"{rate_first:.1f} / {rate_last:.1f}",
         "yes" if rate_last <= 1.5 * rate_first + 5 else "NO"),
        ("fleet analyze on the file (with plots)", f"{analyze_s:.1f} s, exit {analyze_code}",
         "yes" if analyze_s < 60 else "NO"),
    ] + ([("live viewer: messages received", f"{samples[-1]['viewer_msgs']}", "yes" if samples[-1]["viewer_msgs"] else "NO")]
         if args.live else []))
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(2, 2, figsize=(11, 7))
        roles = {"tracker": "tracker", "supervisor": "supervisor", "recorder": "recorder", "router": "router"}
        for name in names:
            rss = [(s["minute"], s["procs"][name]["rss_kb"] / 1024) for s in samples if name in s["procs"]]
            if name in roles or name == "agent-r1":
                ax[0, 0].plot(*zip(*rss), label=name)
        ax[0, 0].set(title="RSS", xlabel="minute", ylabel="MB")
        ax[0, 0].legend(fontsize=8)
        ax[0, 1].plot(mins, size)
        ax[0, 1].set(title="recording size", xlabel="minute", ylabel="MB")
        ax[1, 0].plot(mins, lag)
        ax[1, 0].set(title="tracker lag behind the wall clock", xlabel="minute", ylabel="s")
        ax[1, 1].plot(mins[1:], rate)
        ax[1, 1].set(title="missed commands a minute", xlabel="minute", ylabel="commands")
        fig.suptitle(f"fleet run, n = {args.n}, realtime, {args.minutes:g} min" + (", live view" if args.live else ""))
        fig.tight_layout()
        png = out / "hour.png"
        fig.savefig(png, dpi=90)
        print(f"plot: {png}")
    except Exception as exc:  # noqa: BLE001 - the table stands without the plot
        print(f"no plot: {exc}")


if __name__ == "__main__":
    main()
