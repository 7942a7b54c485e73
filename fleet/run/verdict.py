"""Was a run observed, did it pass, and what to say about it (pure: the supervisor does the I/O).

A run that was not observed did not pass (docs/design.md, Trust): a dead router, tracker,
recorder or agent, a recording that misses ticks the tracker ran or has holes in its
timeline, is a failure with its count. ``decide`` computes the one verdict of a run, which
the console, summary.json, the exit code and ``fleet analyze`` all report.
"""

from __future__ import annotations

import json
from pathlib import Path

from fleet.wire.messages import WORLD_NOT_STARTED

DIED = ("router-died", "tracker-died", "recorder-died")


def tracker_exit_counts(log: Path | None) -> dict | None:
    """A local tracker's own final counts: the JSON line it prints as it exits (None without)."""
    if log is not None and log.exists():
        for line in reversed(log.read_text(errors="replace").splitlines()[-5:]):
            if line.startswith("{"):
                try:
                    counts = json.loads(line)
                    int(counts["ticks"])
                except (ValueError, KeyError, TypeError):
                    return None
                return counts if isinstance(counts, dict) else None
    return None


def tracker_ticks(log: Path | None, final_counts: dict | None) -> int | None:
    """Ticks the tracker ran, by its own account: the JSON exit line of a local tracker's log,
    else the counts of its last event on tracker/events."""
    counts = tracker_exit_counts(log)
    if counts is not None:
        return int(counts["ticks"])
    return final_counts.get("ticks") if final_counts else None


def failures(reason: str, ticks_run: int | None, ticks_recorded: int, tracker_counts: dict | None = None,
             max_lag_s: float | None = None, max_missed: tuple[float, int] | None = None,
             missing: list[tuple[int, int]] | None = None) -> list[str]:
    """What makes the run fail however the formation did: a death, missing ticks, and in
    realtime (realtime_failures) a tracker behind its schedule or stale commands."""
    out = realtime_failures(tracker_counts or {}, max_lag_s, max_missed)
    if reason in DIED:
        out.append(reason.replace("-", " "))
    if ticks_run is None and reason != "interrupted":
        out.append("the tracker's tick count never arrived")
    elif ticks_run is not None and ticks_recorded < ticks_run:
        which = ""
        if missing:
            shown = ", ".join(f"{a}" if a == b else f"{a}-{b}" for a, b in missing[:5])
            which = f" (ticks {shown}{', ...' if len(missing) > 5 else ''})"
        out.append(f"the recording misses {ticks_run - ticks_recorded} of the {ticks_run} ticks the tracker ran{which}")
    return out


def realtime_failures(tc: dict, max_lag_s: float | None, max_missed: tuple[float, int] | None) -> list[str]:
    """On the tracker's counts: a tracker that fell more than max_lag_s behind its wall-clock
    schedule, robots steered by stale commands on more than max_missed = (fraction, robots) of
    their ticks. The supervisor and fleet analyze (from the file) both judge with this."""
    out = []
    lag_ms = tc.get("lag_ms_max", 0)
    if max_lag_s is not None and lag_ms > max_lag_s * 1000:
        out.append(f"not real time: the tracker fell {lag_ms / 1000:.2f} s behind the wall clock "
                   f"(clock.max_lag_s {max_lag_s:g} s)")
    if max_missed is not None:
        bound, robots = max_missed
        missed = missed_frac(tc, robots)
        if missed is not None and missed > bound:
            out.append(f"not real time: {tc['cmd_missing']} of {robots * (int(tc['ticks']) - 1)} robot-ticks "
                       f"({100 * missed:.1f} %) were steered by a stale command, no answer to the tick before "
                       f"(clock.max_missed_frac {bound:g})")
    return out


def missed_frac(tracker_counts: dict, robots: int) -> float | None:
    """The fraction of robot-ticks whose answer to the tick before had not arrived by the tick
    (the realtime tracker's cmd_missing over robots x steps); None without counts. A late answer
    is missing at its tick, so 'missed or late' is this one count."""
    try:
        steps = int(tracker_counts["ticks"]) - 1
        return int(tracker_counts.get("cmd_missing", 0)) / (robots * steps) if steps > 0 and robots > 0 else 0.0
    except (KeyError, TypeError, ValueError):
        return None


def report_lines(observed: dict, tracker_counts: dict, watchdog_s: float) -> list[str]:
    """The console lines about the run's observation: ticks, the tracker's counts, its error,
    faults and link gaps (the formation's lines come from analysis.summary.format_summary)."""
    tc = tracker_counts
    lines = [f"ticks      {observed['ticks_recorded']} recorded of {observed['ticks_run']} run",
             f"counts     missing cmds {tc.get('cmd_missing', 0)}, late {tc.get('cmd_late', 0)}, "
             f"stale {tc.get('cmd_stale', 0)}, overrun ticks {tc.get('ticks_overrun', 0)}, "
             f"from the future {tc.get('cmd_future', 0)}, malformed {tc.get('cmd_malformed', 0)}, "
             f"largest lag {tc.get('lag_ms_max', 0) / 1000:.2f} s, "
             f"watchdog stops {tc.get('watchdog_stops', 0)}, gated fixes {tc.get('fixes_gated', 0)}"]
    if observed.get("missed_frac") is not None:
        lines.append(f"real time  {100 * observed['missed_frac']:.2f} % of robot-ticks steered by a stale command "
                     f"(no answer to the tick before in time)")
        host = observed.get("host_cpu")
        if host is not None:  # the CPU a realtime run did not get: a VM's hypervisor took it
            lines.append(f"host       this host's CPUs {100 * host['busy_frac']:.0f} % busy, "
                         f"{100 * host['steal_frac']:.1f} % taken by the hypervisor (steal) during the run")
    te = observed["tracking_error"]
    if te.get("samples"):
        lines.append(f"tracker    fused pose error {te['rms_xy_m'] * 100:.2f} cm, {te['rms_theta_deg']:.2f} deg RMS")
    lines += [f"fault      {f}" for f in observed["faults"]]
    lines += [f"link gap   {rid}: {gap:.1f} s of sim time without a command (watchdog {watchdog_s:g} s)"
              for rid, gap in observed["link_gaps_s"].items()]
    return lines


ENDED_WELL = ("finished", "passed")  # reasons a run may end with and still pass


def decide(reason: str, criterion: str, formation_passed: bool, failures: list[str]) -> dict:
    """The run's one verdict: ``passed`` (bool), ``verdict`` (passed | failed | refused |
    interrupted), every failure (the formation's among them) and the exit code (0, 1, 2, 130).
    An interrupted run never passed, whatever its criterion; a run whose world kept it from
    starting (a ROS 2 mapping that does not match the lab) was refused, exit 2, with only the
    world's lines; a run with any failure failed."""
    failures = list(dict.fromkeys(failures))
    refused = [f for f in failures if f.startswith(WORLD_NOT_STARTED)]
    if refused and reason != "interrupted":  # nothing moved: what kept it from starting, not its consequences
        return {"passed": False, "verdict": "refused", "failures": refused, "exit_code": 2}
    if criterion != "none" and not formation_passed:
        failures.append(f"the {criterion} formation was not reached and held (criterion.kind {criterion})")
    if reason == "interrupted":
        return {"passed": False, "verdict": "interrupted", "failures": failures, "exit_code": 130}
    if reason not in ENDED_WELL and not any(reason.replace("-", " ") in f for f in failures):
        failures.append(f"the run ended early: {reason.replace('-', ' ')}")
    ok = not failures
    return {"passed": ok, "verdict": "passed" if ok else "failed", "failures": failures, "exit_code": 0 if ok else 1}


def verdict_lines(v: dict) -> list[str]:
    """The console's closing lines: each failure, then the verdict."""
    detail = f" ({v['verdict_detail']})" if v.get("verdict_detail") else ""
    return [f"FAILED     {f}" for f in v["failures"]] + [f"verdict    {v['verdict'].upper()}{detail}"]
