"""fleet analyze: a recording loaded as arrays, its metrics and settling times (plots: fleet.analysis.plots).

Reads only what the MCAP contract promises: the truth channels (t, x, y, theta) and the
fleet.config metadata. Works on recordings of fleet sim and fleet run alike, and on files cut
short by a kill.
"""

from __future__ import annotations

from pathlib import Path
from dataclasses import dataclass, field

import numpy as np

from fleet.wire import keys
from fleet.wire.messages import Clock, Event, Truth, decode, loads_bounded
from fleet.config import Experiment
from fleet.config_io import METADATA_DEPTH, experiment_from_metadata, metadata_doc
from fleet.errors import ConfigError, BadKeyError, MessageError, RecordingError
from fleet.analysis.wholeness import DAMAGED, INCOMPLETE, WHOLE, file_state
from fleet.analysis.reading import iter_messages, read_metadata
from fleet.analysis.summary import deadlock_totals, law_failures, evaluate
from fleet.analysis.tolerances import Tolerances, exact, for_tracker
from fleet.control import bodies
from fleet.control.bodies import MAX_LISTED, contact_record, parse_contact
from fleet.run.verdict import decide, realtime_failures




@dataclass
class RunData:
    exp: Experiment
    ids: list[str]
    edges: list[tuple[int, int]]
    t: np.ndarray  # (T,)
    xy: np.ndarray  # (T, n, 2)
    theta: np.ndarray  # (T, n)
    counts: dict[str, int]  # messages per topic
    events: list[dict]  # valid events, each with the key it came on
    malformed: int = 0  # recorded payloads that fail their model (kept in the file, not used)
    ticks: set[int] | None = None  # the tracker's clock seqs recorded (None: no clock channel, fleet sim)
    v: np.ndarray | None = None  # (T, n) the executed speeds on the truth
    contacts: dict | None = None  # the contact record (fleet.control.bodies), filled by load
    file: dict | None = None  # is the file whole (fleet.analysis.wholeness.file_state)
    sim_law_faults: list[str] = field(default_factory=list)  # fleet sim's: robots its custom law failed on


def load(path) -> RunData:
    """Truth samples of every robot, aligned on their stamps (incomplete stamps dropped)."""
    if not Path(path).is_file():
        raise RecordingError(f"{path}: no such recording")
    state = file_state(path)
    meta = read_metadata(path)
    try:  # the same bounded loader as the wire: no metadata can raise past here
        doc = metadata_doc(meta)
        exp = experiment_from_metadata(meta, doc)
    except (KeyError, ValueError, TypeError, MessageError, ConfigError) as exc:
        raise RecordingError(f"{path}: unreadable fleet.config metadata: {str(exc).splitlines()[0][:200]}") from None
    ids = list(doc["ids"])
    index = {rid: k for k, rid in enumerate(ids)}
    by_t: dict[float, dict[int, tuple[float, float, float]]] = {}
    counts: dict[str, int] = {}
    events = []
    malformed = 0
    ticks: set[int] | None = None
    parsed: dict[str, keys.Parsed | None] = {}  # each topic's key parsed once, not once a message
    for topic, _log, data in iter_messages(path):
        counts[topic] = counts.get(topic, 0) + 1
        p = parsed.get(topic, False)
        if p is False:
            try:
                p = keys.parse(topic)
            except BadKeyError:
                p = None
            parsed[topic] = p
        if p is None:
            continue  # a viewer channel or a foreign topic
        try:
            if p.kind == "robot" and p.topic == "truth" and p.robot in index:
                m = decode(Truth, data)
                by_t.setdefault(m.t, {})[index[p.robot]] = (m.x, m.y, m.theta, m.v)
            elif p.is_events:
                events.append({"key": topic, "kind_of_key": p.kind, **decode(Event, data).model_dump()})
            elif p.kind == "clock":
                ticks = ticks if ticks is not None else set()
                ticks.add(decode(Clock, data).seq)
        except MessageError:
            malformed += 1  # recorded as it came (forensics); never trusted

    stamps = sorted(t for t, row in by_t.items() if len(row) == len(ids))
    if not stamps:
        raise RecordingError(f"{path}: no complete truth sample of all {len(ids)} robots")
    arr = np.array([[by_t[t][k] for k in range(len(ids))] for t in stamps], float)
    run = RunData(exp, ids, [tuple(e) for e in doc["edges"]], np.array(stamps), arr[:, :, :2], arr[:, :, 2],
                  counts, events, malformed, ticks, arr[:, :, 3], file=state)
    run.contacts = contacts_of(run) or _sim_contacts(meta)
    run.sim_law_faults = _sim_law_faults(meta)
    if run.contacts is None:  # neither the tracker's nor fleet sim's record: judged between the samples
        area = exp.arena.area if exp.arena is not None else None
        run.contacts = bodies.from_samples(run.t, run.xy, exp.robots.radius, ids, area)
    return run


def _sim_law_faults(meta: dict) -> list[str]:
    """fleet sim's record of the robots its custom law failed on (metadata ``sim_law_faults``)."""
    try:
        rec = loads_bounded(meta["sim_law_faults"].encode(), "sim_law_faults", max_depth=METADATA_DEPTH)
    except (KeyError, ValueError, TypeError, MessageError):
        return []
    return [str(x)[:500] for x in rec[:100]] if isinstance(rec, list) else []


def _sim_contacts(meta: dict) -> dict | None:
    """fleet sim's own contact record (metadata ``sim_contacts``), if the file has a valid one."""
    try:
        rec = loads_bounded(meta["sim_contacts"].encode(), "sim_contacts", max_depth=METADATA_DEPTH)
        return contact_record(int(rec["count"]), rec["first_t"], list(rec["pairs"]), int(rec["stopped_robots"]))
    except (KeyError, ValueError, TypeError):
        return None


def contacts_of(run: RunData) -> dict | None:
    """The plant's own contact record, from tracker/events: the count of its last event and the
    pairs and times of its contact faults. None without a tracker (fleet sim: judged between
    the samples)."""
    tracker = [e for e in run.events if e["kind_of_key"] == "tracker"]
    if not tracker:
        return None
    count = max((e["counts"].get("contacts", 0) for e in tracker), default=0)
    pairs = []
    for e in tracker:
        ab = parse_contact(e["detail"]) if e["kind"] == "fault" else None
        if ab is not None:
            pairs.append([ab[0], ab[1], round(float(e["t"] or 0.0), 4)])
    count = max(count, len(pairs))
    stopped = max((e["counts"].get("contact_stops", 0) for e in tracker), default=0)
    return contact_record(count, pairs[0][2] if pairs else None, pairs[:MAX_LISTED], stopped)


HOLE_FACTOR = 1.5  # a gap between truth samples longer than this many sampling periods is a hole


def holes(t: np.ndarray) -> list[tuple[float, float]]:
    """(start, length) of every gap in the truth timeline longer than HOLE_FACTOR periods (the
    period is the median spacing: the tracker's tick, or fleet sim's record rate)."""
    if len(t) < 3:
        return []
    dt = np.diff(t)
    period = float(np.median(dt))
    big = np.flatnonzero(dt > HOLE_FACTOR * period + 1e-9)
    return [(float(t[k]), float(dt[k])) for k in big]


def run_end(run: RunData) -> float:
    """Where the run says it ended [s]: the tracker's last event (finished, or stopped early by a
    stop-on-pass, a signal or a lost robot), else (fleet sim) duration_s."""
    final = next((e for e in reversed(run.events) if e["kind_of_key"] == "tracker"
                  and e["kind"] in ("finished", "stopped") and e.get("t") is not None), None)
    return float(final["t"]) if final is not None else float(run.exp.duration_s)


def ends_early(run: RunData) -> str | None:
    """'the file ends at t = 10.2 s of 20.0' when the truth stops more than 1.5 sampling periods
    before the run's end (a cut file, or a recovered one); None when it reaches it, or when the
    file holds the run's end itself: the supervisor's 'stopped' event, its last word, saying why
    the run ended (a dead router, a stop-on-pass), which the verdict then judges."""
    if any(e["kind_of_key"] == "supervisor" and e["kind"] == "stopped" for e in run.events):
        return None
    end = run_end(run)
    period = float(np.median(np.diff(run.t))) if len(run.t) > 2 else 1.0 / run.exp.record.truth_hz
    last = float(run.t[-1])
    if last < end - HOLE_FACTOR * period - 1e-9:
        return f"the file ends at t = {last:.1f} s of {end:.1f}"
    return None


def integrity(run: RunData) -> dict:
    """What the recording itself says about whether the run was observed: holes in the truth
    timeline, ticks the tracker says it ran against those recorded, and how the supervisor
    said the run ended. Provenance is the key: only tracker/events count the ticks, only
    supervisor/events give the reason."""
    failures = []
    gaps = holes(run.t)
    if gaps:
        start, length = max(gaps, key=lambda g: g[1])
        failures.append(f"the recording has {len(gaps)} hole(s) in its timeline, the longest {length:.2f} s "
                        f"at t = {start:.2f} s")
    out: dict = {"holes": [[round(s, 6), round(g, 6)] for s, g in gaps], "failures": failures}
    out["ends_early"] = ends_early(run)
    if run.ticks is None:  # fleet sim: no tracker, no supervisor
        return out
    tracker = [e for e in run.events if e["kind_of_key"] == "tracker"]
    final = next((e for e in reversed(tracker) if e["kind"] in ("finished", "stopped")), None)
    ran = final["counts"].get("ticks") if final is not None else None
    out.update(ticks_recorded=len(run.ticks), ticks_run=ran)
    if ran is None:
        failures.append("the tracker's tick count never arrived (no 'finished' event on tracker/events)")
    elif len(run.ticks) < ran:
        failures.append(f"the recording misses {ran - len(run.ticks)} of the {ran} ticks the tracker ran")
    clock = run.exp.clock
    if final is not None and clock.mode == "realtime":  # the real-time bounds, on the tracker's own counts
        failures += realtime_failures(final["counts"], clock.max_lag_s, (clock.max_missed_frac, len(run.ids)))
    stopped = [e for e in run.events if e["kind_of_key"] == "supervisor" and e["kind"] == "stopped"]
    if stopped:  # judged by verdict.decide
        out["reason"] = stopped[-1]["detail"]
    return out


def tolerances_of(run: RunData) -> Tolerances:
    """The strict tolerances for the poses the recorded robots steered on: a networked run's
    (it has the tracker's clock) the configured tracker's fused poses, fleet sim's exact ones."""
    return for_tracker(run.exp) if run.ticks is not None else exact(run.exp)


def truth_source(exp) -> str:
    """What the recording's truth channels hold: the world's truth, or (a lab) the mocap's fixes."""
    if exp.world.kind == "sim":
        return "the simulated plant"
    topic = exp.world.ros2.topics.truth
    if topic:
        return f"the ROS 2 world's truth topic ({topic})"
    return "the mocap fixes in the body frame (no ground truth: a lab's run)"


def analyze(path, run: RunData | None = None) -> dict:
    """The same summary schema as fleet sim and fleet run print (``run``: the file already loaded)."""
    run = run or load(path)
    out = evaluate(run.exp, run.t, run.xy, run.theta, run.contacts, run.v, tolerances_of(run))
    out["file"] = Path(path).name  # the file's name, never a machine's absolute path (it is committed)
    out["robots"] = run.ids
    out["messages"] = sum(run.counts.values())
    out["malformed_messages"] = run.malformed
    out["recording"] = integrity(run)
    out["truth_source"] = truth_source(run.exp)
    last: dict[str, dict] = {}  # each agent's newest counts, on its own events key
    by_robot: dict[str, dict] = {}
    for e in run.events:
        if e["kind_of_key"] == "robot" and e.get("counts"):
            last[e["key"]] = e["counts"]
            by_robot[e["key"].rsplit("/", 2)[-2]] = e["counts"]  # fleet/<run>/robot/<id>/events
    if (dl := deadlock_totals(list(last.values()))) is not None:
        out["deadlocks"] = dl
    # a ROS 2 world's faults (a robot whose sensors went quiet: stopped) fail the run, from the file too
    out["world_faults"] = [e["detail"] for e in run.events if e["kind_of_key"] == "tracker" and e["kind"] == "fault"
                           and str(e.get("detail", "")).startswith("world:")]
    out["law_faults"] = law_failures(by_robot) + run.sim_law_faults  # a custom law that failed on a robot
    v = decide(out["recording"].get("reason", "finished"), out["criterion"], out["formation_passed"],
               out["recording"]["failures"] + ([out["contact_failure"]] if out["contact_failure"] else [])
               + out["world_faults"] + out["law_faults"])
    out["file_state"] = run.file
    v = whole_or_not(v, run.file, out["recording"]["ends_early"])
    out.update(passed=v["passed"], verdict=v["verdict"], failures=v["failures"], exit_code=v["exit_code"])
    if v.get("verdict_detail"):
        out["verdict_detail"] = v["verdict_detail"]
    return out


def recording_state(run: RunData) -> str:
    """whole, damaged or incomplete: the file itself, then whether its truth reaches the run's end."""
    if run.file is not None and run.file["state"] != WHOLE:
        return run.file["state"]
    return INCOMPLETE if ends_early(run) else WHOLE


def whole_or_not(v: dict, file: dict | None, early: str | None) -> dict:
    """A file that is not whole, or whose truth ends before the run did, is analysed as far as it
    goes and never passes: DAMAGED (a CRC, a count, a record) or INCOMPLETE (cut short, or
    recovered: the run's end is not in it), exit 1. An interrupted run stays interrupted."""
    if file is not None and file["state"] != WHOLE:
        verdict, detail = file["state"], file["detail"]
        if early and file["state"] != DAMAGED:
            detail = f"{early}; {detail}"
    elif early:
        verdict, detail = INCOMPLETE, early
    else:
        return v
    if v["verdict"] == "interrupted":
        return {**v, "failures": [f"the recording is {verdict}: {detail}"] + v["failures"]}
    return {"passed": False, "verdict": verdict, "verdict_detail": detail, "exit_code": 1,
            "failures": [f"the recording is {verdict}: {detail}"] + v["failures"]}
