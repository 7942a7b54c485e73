"""The test world for an experiment's robots (``fleet testworld CONFIG.yaml``: fleet/cli/testworld.py).

Starts one robot process per robot at its initial pose (the experiment's, seeded), with the
topics and marker offsets of its world.ros2 section, and the mocap; waits until each says it is
ready; then runs until SIGINT or SIGTERM, and stops them all. The ground truth goes on
/testworld/<id>/truth (set world.ros2.topics.truth to it to judge a rehearsal on it), and with
--log-dir as JSON lines per robot.
"""

from __future__ import annotations

import ctypes
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

TRUTH = "/testworld/{id}/truth"
READY_S = 60.0


def _die_with_parent() -> None:  # a launcher killed outright leaves no robots driving
    try:
        ctypes.CDLL("libc.so.6").prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except OSError:
        pass


def commands(exp, log_dir: Path | None, mocap: dict) -> list[tuple[str, list[str]]]:
    """(name, argv) of every process of the test world for a resolved experiment with a ros2 world."""
    from tracker_sim.worlds.ros2 import topics_for

    cfg = exp.world.ros2
    topics = topics_for(exp)
    py = [sys.executable, "-m"]
    common = ["--domain-id", str(cfg.domain_id), "--network", cfg.network]
    out, bodies = [], []
    for k, (rid, pose) in enumerate(zip(exp.robots.id_list(), exp.robots.poses)):
        tp = topics[rid]
        truth = TRUTH.replace("{id}", rid)
        argv = py + ["tracker_sim.testworld.robot", "--name", rid, "--pose", repr(pose.x), repr(pose.y),
                     repr(pose.theta), "--cmd", tp["cmd"], "--cmd-type", cfg.cmd_type, "--odom", tp["odom"],
                     "--truth", truth, "--speed", repr(exp.robots.speed), "--omega-max", repr(exp.robots.omega_max),
                     "--seed", str(exp.seed * 1000 + k), "--frame", cfg.frame_id] + common
        if log_dir is not None:
            argv += ["--log", str(log_dir / f"{rid}.jsonl")]
        out.append((f"robot-{rid}", argv))
        r = cfg.robots.get(rid)
        off = r.offset if r is not None else (0.0, 0.0, 0.0)
        name = (r.mocap_name if r is not None else None) or rid
        bodies += ["--body", f"{name}={truth}={tp['mocap']}={off[0]!r},{off[1]!r},{off[2]!r}"]
    extra = [f"--{k.replace('_', '-')}={v}" for k, v in mocap.items() if v is not None]
    out.append(("mocap", py + ["tracker_sim.testworld.mocap", "--frame", cfg.frame_id, "--seed", str(exp.seed)]
                + bodies + extra + common))
    return out


class TestWorld:
    """The test world's processes, started and waited for; stop() ends them."""

    __test__ = False  # not a pytest class

    def __init__(self, exp, log_dir: Path | None = None, mocap: dict | None = None, env=None):
        self.procs: dict[str, subprocess.Popen] = {}
        self.log_dir = Path(log_dir) if log_dir is not None else None
        if self.log_dir is not None:
            self.log_dir.mkdir(parents=True, exist_ok=True)
        ready = {}
        try:
            for name, argv in commands(exp, self.log_dir, mocap or {}):
                err = open(self.log_dir / f"{name}.log", "w") if self.log_dir is not None else subprocess.DEVNULL
                p = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=err, text=True, env=env,
                                     preexec_fn=_die_with_parent, start_new_session=True)
                self.procs[name] = p
                ev = ready[name] = threading.Event()
                threading.Thread(target=self._read, args=(p, ev), daemon=True).start()
            end = time.monotonic() + READY_S
            for name, ev in ready.items():
                if not ev.wait(max(0.0, end - time.monotonic())) or self.procs[name].poll() is not None:
                    raise RuntimeError(f"test world: {name} did not come up"
                                       + (f" (see {self.log_dir / (name + '.log')})" if self.log_dir else ""))
        except BaseException:
            self.stop()
            raise

    @staticmethod
    def _read(p: subprocess.Popen, ev: threading.Event) -> None:
        for line in p.stdout:
            if line.strip() == "ready":
                ev.set()
        ev.set()  # it ended: the waiter sees poll() is not None

    def cpu_s(self) -> dict[str, float]:
        """CPU seconds (user + system) each live process has used so far (/proc; Linux)."""
        tick = os.sysconf("SC_CLK_TCK")
        out = {}
        for name, p in self.procs.items():
            try:
                fields = Path(f"/proc/{p.pid}/stat").read_text().rsplit(")", 1)[1].split()
                out[name] = (int(fields[11]) + int(fields[12])) / tick
            except (OSError, IndexError, ValueError):
                pass
        return out

    def kill(self, name: str, sig=signal.SIGKILL) -> None:
        os.killpg(self.procs[name].pid, sig)

    def stop(self, grace_s: float = 5.0) -> None:
        for p in self.procs.values():
            if p.poll() is None:
                try:
                    os.killpg(p.pid, signal.SIGTERM)
                except ProcessLookupError:
                    pass
        end = time.monotonic() + grace_s
        for p in self.procs.values():
            try:
                p.wait(max(0.1, end - time.monotonic()))
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()
