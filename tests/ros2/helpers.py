"""A ROS 2 test world and a `fleet run` against it, as real processes (loopback-confined DDS)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import yaml

from tests.waiting import wait_until  # noqa: F401 - the ros2 tests' polling of the test world's files

ROOT = Path(__file__).resolve().parents[2]
FIG08 = ROOT / "configs" / "paper" / "fig08_circle_complete.yaml"


def ros2_experiment(name: str, domain_id: int, duration_s: float = 40.0, **over) -> dict:
    """Fig. 8's robots (Scarab bodies, safety on) on a ros2 world judged on the test world's truth."""
    d = yaml.safe_load(FIG08.read_text())
    d.update(name=name, duration_s=duration_s, clock={"mode": "realtime"},
             world={"kind": "ros2", "ros2": {"domain_id": domain_id, "network": "loopback",
                                             "topics": {"truth": "/testworld/{id}/truth"},
                                             "robots": {"r1": {"mocap_name": "scarab_a", "offset": [0.03, 0.0, 90.0]}}}})
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(d.get(k), dict):
            d[k] = {**d[k], **v}
        else:
            d[k] = v
    return d


def write(folder: Path, data: dict) -> Path:
    p = folder / f"{data['name']}.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


def resolved(path: Path):
    from fleet.config import resolve
    from fleet.config_io import load_experiment

    return resolve(load_experiment(path))


def start_run(config: Path, out: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "fleet", "run", str(config), "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)


def truth_rows(log_dir: Path, rid: str) -> list[dict]:
    f = log_dir / f"{rid}.jsonl"
    if not f.exists():
        return []
    rows = []
    for line in f.read_text().splitlines():
        try:
            rows.append(json.loads(line))
        except ValueError:
            pass  # the line being written
    return rows


def moving(log_dir: Path, ids) -> bool:
    """Every robot has driven (v != 0) in its newest rows."""
    return all(any(r["v"] != 0.0 for r in truth_rows(log_dir, rid)[-3:]) for rid in ids)


def stopped_row(log_dir: Path, rid: str, hold_s: float = 0.6) -> dict | None:
    """The first row of the robot's newest stretch of v = omega = 0, if that stretch is at least
    hold_s long; else None. Its timed_out says whether the base's own cmd_vel timeout stopped it
    (True) or a zero command did (False)."""
    rows = truth_rows(log_dir, rid)
    if not rows:
        return None
    k = len(rows)
    while k > 0 and rows[k - 1]["v"] == 0.0 and rows[k - 1]["omega"] == 0.0:
        k -= 1
    if k == len(rows):
        return None
    return rows[k] if rows[-1]["wall_ns"] - rows[k]["wall_ns"] >= hold_s * 1e9 else None


def zero_since(log_dir: Path, rid: str, since_ns: int) -> int | None:
    """When the robot's base received its newest zero command [wall ns], if that was at or
    after since_ns (a stop from fleet); None if no zero reached it since. Read from the base's
    own receipt, not from the first standing row: a base starved of CPU for its cmd_vel timeout
    (the hypervisor, a shutdown burst) stands by its timeout a tick before the zero is handled."""
    rows = truth_rows(log_dir, rid)
    got = max((r.get("zero_ns") or 0 for r in rows), default=0)
    return got if got >= since_ns else None


def stalled_s(log_dir: Path, rid: str, from_ns: int, to_ns: int, step_s: float = 0.04) -> float:
    """How long the robot's base did not run between from_ns and to_ns [s]: the time its own
    rows stood apart beyond two of its steps (a process the host starved of CPU, or froze,
    neither steps nor stops; its stop is judged on the time it ran)."""
    at = [r["wall_ns"] for r in truth_rows(log_dir, rid) if from_ns <= r["wall_ns"] <= to_ns]
    return sum(max(0.0, (b - a) / 1e9 - step_s) for a, b in zip(at, at[1:]) if (b - a) / 1e9 > 2 * step_s)


def stopped_since(log_dir: Path, rid: str, hold_s: float = 0.6) -> int | None:
    """The wall time [ns] from which the robot has stood still (stopped_row), or None."""
    row = stopped_row(log_dir, rid, hold_s)
    return None if row is None else row["wall_ns"]


def all_stopped(log_dir: Path, ids, hold_s: float = 0.6) -> dict[str, dict] | None:
    """Each robot's first standing row (stopped_row), once every one of them stands still."""
    got = {rid: stopped_row(log_dir, rid, hold_s) for rid in ids}
    return got if all(v is not None for v in got.values()) else None


def ros_node(name: str, domain_id: int):
    """(rclpy, context, node) of a test's helper process, confined to loopback as the test world's are."""
    from tracker_sim.testworld.common import start

    return start(name, domain_id, "loopback")


def wait_matched(*pubs, timeout_s: float = 10.0) -> None:
    """Until every publisher has a subscriber (rclpy has no event for it: its count is polled)."""
    wait_until(lambda: all(p.get_subscription_count() > 0 for p in pubs), timeout_s, "a matching subscriber",
               every_s=0.02)


def kill_group(p: subprocess.Popen, sig) -> None:
    try:
        os.killpg(p.pid, sig)
    except ProcessLookupError:
        pass


def finish(p: subprocess.Popen, timeout_s: float = 60.0) -> tuple[int, str]:
    try:
        out, _ = p.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        kill_group(p, signal.SIGKILL)
        out, _ = p.communicate()
    return p.returncode, out


def pid_of(out: Path, name: str) -> int:
    """A child's pid from the run folder's pids.json (the supervisor writes it once all started)."""
    return int(json.loads((out / "pids.json").read_text())[name])
