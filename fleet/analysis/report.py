"""fleet analyze: a recording loaded as arrays, its metrics and settling times (plots: fleet.analysis.plots).

Reads only what the MCAP contract promises: the truth channels (t, x, y, theta) and the
fleet.config metadata. Works on recordings of fleet sim and fleet run alike, and on files cut
short by a kill.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

from fleet.wire import keys
from fleet.wire.messages import Event, Truth, decode
from fleet.config import Experiment
from fleet.config_io import experiment_from_metadata
from fleet.errors import KeyError_, MessageError, RecordingError
from fleet.analysis.recording import iter_messages, read_metadata
from fleet.analysis.summary import evaluate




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


def load(path) -> RunData:
    """Truth samples of every robot, aligned on their stamps (incomplete stamps dropped)."""
    meta = read_metadata(path)
    try:
        doc = json.loads(meta["json"])
        exp = experiment_from_metadata(meta)
    except (KeyError, ValueError) as exc:
        raise RecordingError(f"{path}: unreadable fleet.config metadata: {exc}") from None
    ids = list(doc["ids"])
    index = {rid: k for k, rid in enumerate(ids)}
    by_t: dict[float, dict[int, tuple[float, float, float]]] = {}
    counts: dict[str, int] = {}
    events = []
    malformed = 0
    for topic, _log, data in iter_messages(path):
        counts[topic] = counts.get(topic, 0) + 1
        try:
            p = keys.parse(topic)
        except KeyError_:
            continue  # a viewer channel or a foreign topic
        try:
            if p.kind == "robot" and p.topic == "truth" and p.robot in index:
                m = decode(Truth, data)
                by_t.setdefault(m.t, {})[index[p.robot]] = (m.x, m.y, m.theta)
            elif p.is_events:
                events.append({"key": topic, **decode(Event, data).model_dump()})
        except MessageError:
            malformed += 1  # recorded as it came (forensics); never trusted

    stamps = sorted(t for t, row in by_t.items() if len(row) == len(ids))
    if not stamps:
        raise RecordingError(f"{path}: no complete truth sample of all {len(ids)} robots")
    arr = np.array([[by_t[t][k] for k in range(len(ids))] for t in stamps], float)
    return RunData(exp, ids, [tuple(e) for e in doc["edges"]], np.array(stamps), arr[:, :, :2], arr[:, :, 2],
                   counts, events, malformed)


def analyze(path) -> dict:
    """The same summary schema as fleet sim and fleet run print."""
    run = load(path)
    out = evaluate(run.exp, run.t, run.xy, run.theta)
    out["file"] = str(path)
    out["robots"] = run.ids
    out["messages"] = sum(run.counts.values())
    out["malformed_messages"] = run.malformed
    return out
