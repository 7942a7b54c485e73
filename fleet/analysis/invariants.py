"""What a run's recording must show whatever faults the run met (bench/faults.py's fault harness).

Pure over the file and the resolved experiment: the ticks it holds, the truth of every robot
and every command, each decoded with its wire model. The checks:

- ``missing_ticks``: the ticks the tracker ran (its own count) that the recording lacks;
- ``unsanctioned_motion``: truth samples where a robot moved (v or omega not 0) without a
  recorded command of its own that is young enough and says exactly that motion: the tracker
  applies a command (clipped to the robot's limits) only until it is watchdog_s old, so a
  motion with none is a robot driving itself;
- ``first_divergence``: where two lockstep runs of one config part, truth against truth;
- ``open_ticks``: the ticks some robot did not answer in time (lockstep), where a faulted
  run may rightly part from the fault-free one.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from fleet.analysis.reading import iter_messages
from fleet.config import Experiment
from fleet.errors import BadKeyError, MessageError
from fleet.wire import keys
from fleet.wire.messages import Clock, Cmd, Truth, decode


@dataclass
class Motion:
    """What a recording says happened: each robot's truth and commands in time order."""

    truth: dict[str, list[Truth]] = field(default_factory=dict)
    cmds: dict[str, list[Cmd]] = field(default_factory=dict)
    ticks: set[int] = field(default_factory=set)
    # (robot, seq) of each command recorded before the clock of the tick after the one it
    # answers: through one router, the causal order of receipt (the lockstep tracker publishes
    # tick k + 1 only after it has the answers to k), so the answer was in time
    in_time: set[tuple[str, int]] = field(default_factory=set)
    malformed: int = 0


def read_motion(path) -> Motion:
    m = Motion()
    newest = -1  # the newest tick whose clock is recorded so far, in file (receipt) order
    for topic, _t, data in iter_messages(path):
        try:
            p = keys.parse(topic)
            if p.kind == "clock":
                seq = decode(Clock, data).seq
                m.ticks.add(seq)
                newest = max(newest, seq)
            elif p.kind == "robot" and p.topic == "truth":
                m.truth.setdefault(p.robot, []).append(decode(Truth, data))
            elif p.kind == "robot" and p.topic == "cmd":
                c = decode(Cmd, data)
                m.cmds.setdefault(p.robot, []).append(c)
                if c.seq >= newest:
                    m.in_time.add((p.robot, c.seq))
        except (BadKeyError, MessageError):
            m.malformed += 1
    for rows in (*m.truth.values(), *m.cmds.values()):
        rows.sort(key=lambda r: r.t)
    return m


def missing_ticks(m: Motion, ticks_run: int) -> list[int]:
    return sorted(set(range(ticks_run)) - m.ticks)


def unsanctioned_motion(m: Motion, exp: Experiment) -> list[tuple[str, float]]:
    """(robot, t) of every truth sample whose motion no recorded command of that robot allows.

    A command answering tick t_c moves the robot from the step after t_c on (so t_c <= t - dt),
    applied at its receipt: at t_c in lockstep, no later than t_c + stale_s in realtime (older
    ones are refused); it holds while at most watchdog_s old by the tracker's clock."""
    lim = exp.robots
    dt = 1.0 / exp.tracker.pose_hz
    age = exp.tracker.watchdog_s + dt + (exp.agent.stale_s if exp.clock.mode == "realtime" else 0.0) + 1e-9
    bad = []
    for rid, rows in m.truth.items():
        cmds = m.cmds.get(rid, [])
        said = [(c.t, min(max(c.v, -lim.speed), lim.speed), min(max(c.omega, -lim.omega_max), lim.omega_max))
                for c in cmds]
        lo = 0
        for tr in rows:
            if tr.v == 0.0 and tr.omega == 0.0:
                continue
            while lo < len(said) and said[lo][0] < tr.t - age:
                lo += 1
            ok = any(abs(v - tr.v) <= 1e-12 and abs(om - tr.omega) <= 1e-12
                     for t_c, v, om in said[lo:] if t_c <= tr.t - dt + 1e-9)
            if not ok:
                bad.append((rid, tr.t))
    return bad


def open_ticks(m: Motion, robots: list[str]) -> list[int]:
    """Lockstep: ticks (by seq) that some robot did not answer in time (no command of it
    answering the tick recorded before the next tick's clock): from there the plant ran on an
    older command (or none), and the run may part from another of the same config."""
    last = max(m.ticks, default=-1)
    return [k for k in range(last) if any((rid, k) not in m.in_time for rid in robots)]


def first_divergence(a: Motion, b: Motion, tol: float = 0.0) -> float | None:
    """The first sim time at which two recordings' truths differ (by more than tol in x, y or
    theta), over the times both hold; None if they agree everywhere."""
    first = None
    for rid, rows in a.truth.items():
        other = {r.t: r for r in b.truth.get(rid, [])}
        for r in rows:
            o = other.get(r.t)
            if o is None:
                continue
            if max(abs(r.x - o.x), abs(r.y - o.y), abs(r.theta - o.theta)) > tol:
                first = r.t if first is None else min(first, r.t)
                break
    return first
