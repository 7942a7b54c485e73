"""Latency across the emulated LAN: python -m bench.lan [--robots 5 20] [--seconds 15]. Root only.

Each robot, the tracker and the router/supervisor on hosts of their own (network namespaces on
one bridge, tests/integration/netns.py), a real `fleet run --deploy lan` in realtime over plain
TCP (--insecure) and over mutual TLS. The pose -> command round trip is read from the recording:
for robot i and tick k, the recorder's receipt time of cmd k minus that of pose k (both arrive
through the router, so it is router -> agent host -> router, plus the agent's work).
"""

from __future__ import annotations

import argparse
import json
import platform
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]


def run_once(n: int, seconds: float, tls: bool) -> np.ndarray:
    from fleet.analysis.reading import iter_received
    from tests.integration import netns

    netns.remove_stale()
    lan = netns.Lan(["sup", "trk", *(f"r{k + 1}" for k in range(n))])
    try:
        with tempfile.TemporaryDirectory() as tmp:
            tmp = Path(tmp)
            side = float(max(1.0, 0.4 * np.sqrt(n)))
            cfg = {"name": "benchlan", "seed": 1, "duration_s": seconds,
                   "robots": {"count": n, "random": {"area": [-side, side, -side, side], "min_separation": 0.3}},
                   "topology": "complete", "law": {"name": "circular-vision", "kappa": 0.05, "omega0": 0.2},
                   "criterion": {"kind": "none"}, "clock": {"mode": "realtime"}}
            (tmp / "b.yaml").write_text(yaml.safe_dump(cfg))
            scheme = "tls" if tls else "tcp"
            ep = f"{scheme}/{lan.addr('sup')}:7447"
            sup = subprocess.Popen(lan.argv("sup", [sys.executable, "-m", "fleet", "run", str(tmp / "b.yaml"),
                                                     "--deploy", "lan", "--listen", ep, "--advertise", ep,
                                                     "--out", str(tmp / "run"), "--startup-timeout", "60",
                                                     *([] if tls else ["--insecure"])]),
                                   cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
            hosts = []
            cmds = []
            for line in sup.stdout:
                if line.strip().startswith("fleet "):
                    cmds.append(line.split())
                    if len(cmds) == n + 1:
                        break
            for c in cmds:
                host = "trk" if c[1] == "tracker" else c[c.index("--id") + 1]
                hosts.append(subprocess.Popen(lan.argv(host, [sys.executable, "-m", "fleet", *c[1:]]), cwd=ROOT,
                                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
            sup.communicate(timeout=seconds * 4 + 120)
            for h in hosts:
                h.wait(timeout=60)
            pose, cmd = {}, {}
            for topic, _sim_ns, log_ns, data in iter_received(tmp / "run" / "run.mcap"):  # receipt wall time
                parts = topic.split("/")
                if log_ns is not None and len(parts) == 5 and parts[4] in ("pose", "cmd"):
                    m = json.loads(data)
                    (pose if parts[4] == "pose" else cmd).setdefault((parts[3], m["seq"]), log_ns)
            lat = [cmd[k] - pose[k] for k in cmd if k in pose and cmd[k] >= pose[k]]
            return np.array(lat) / 1e6  # ms
    finally:
        lan.close()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", type=int, nargs="+", default=[5, 20])
    ap.add_argument("--seconds", type=float, default=15.0)
    args = ap.parse_args()
    from tests.integration import netns

    why = netns.unavailable()
    if why:
        sys.exit(f"bench.lan: {why}")
    print(f"machine: {platform.machine()}, Linux {platform.release()}, python {platform.python_version()}")
    print(f"\npose -> command round trip across the emulated LAN (realtime 20 Hz, {args.seconds:g} s, recorder's view)")
    print(f"{'robots':>6}  {'link':>14}  {'samples':>7}  {'p50 [ms]':>8}  {'p99 [ms]':>8}  {'max [ms]':>8}")
    for n in args.robots:
        for tls in (False, True):
            lat = run_once(n, args.seconds, tls)
            link = "mutual TLS" if tls else "TCP (insecure)"
            print(f"{n:>6}  {link:>14}  {len(lat):>7}  {np.percentile(lat, 50):>8.2f}  {np.percentile(lat, 99):>8.2f}  "
                  f"{lat.max():>8.2f}", flush=True)


if __name__ == "__main__":
    main()
