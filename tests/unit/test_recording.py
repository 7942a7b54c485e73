"""Recordings read back by the DESIGN.md contract alone, and recovery of cut-short files."""

import json
import os

import pytest
from mcap.reader import make_reader

from fleet.config import parse_experiment
from fleet.analysis.recording import RecordingWriter, iter_messages, read_metadata, recover, write_sim_result
from fleet.sim import simulate
from tests.conftest import experiment


def read_contract(path):
    """What a foreign tool would do: truth channels + fleet.config metadata, json decode."""
    with open(path, "rb") as f:
        reader = make_reader(f)
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        truth = {}
        for schema, channel, message in reader.iter_messages():
            assert channel.message_encoding == "json" and schema.encoding == "jsonschema"
            if channel.topic.endswith("/truth"):
                truth.setdefault(channel.topic, []).append(json.loads(message.data))
        attachments = [a.name for a in reader.iter_attachments()]
    return meta, truth, attachments


def test_sim_recording_follows_the_contract(tmp_path):
    exp = parse_experiment(experiment(duration_s=5.0))
    res = simulate(exp)
    path = write_sim_result(res, tmp_path / "run.mcap", b"name: t\n")
    assert not (tmp_path / "run.mcap.part").exists()
    meta, truth, att = read_contract(path)
    cfg = json.loads(meta["fleet.config"]["json"])
    assert meta["fleet.config"]["version"]
    assert cfg["ids"] == ["r1", "r2", "r3", "r4", "r5"] and len(cfg["edges"]) == 10
    assert set(truth) == {f"fleet/t/robot/r{k}/truth" for k in range(1, 6)}
    first = truth["fleet/t/robot/r1/truth"]
    assert len(first) == len(res.t)
    assert {"t", "x", "y", "theta"} <= set(first[0])
    assert first[-1]["x"] == pytest.approx(res.xy[-1, 0, 0])
    assert att == ["experiment.yaml"]


def test_cut_short_file_is_readable_and_recoverable(tmp_path):
    path = tmp_path / "cut.mcap"
    w = RecordingWriter(path, {"json": "{}", "version": "x"}, flush_s=1e9)
    for k in range(3000):
        w.write("fleet/t/robot/a/truth", json.dumps({"t": k, "x": 0, "y": 0, "theta": 0}).encode(), k)
        if k == 1999:
            w.flush()
    w._file.flush()
    os.fsync(w._file.fileno())
    cut = w.part.read_bytes()  # as a SIGKILL would leave it: no summary, open chunk lost
    (tmp_path / "killed.mcap").write_bytes(cut)
    msgs = list(iter_messages(tmp_path / "killed.mcap"))
    assert len(msgs) == 2000
    assert read_metadata(tmp_path / "killed.mcap")["version"] == "x"
    counts = recover(tmp_path / "killed.mcap", tmp_path / "fixed.mcap")
    assert counts["messages"] == 2000
    with open(tmp_path / "fixed.mcap", "rb") as f:
        reader = make_reader(f)
        assert reader.get_summary().statistics.message_count == 2000
        assert sum(1 for _ in reader.iter_messages()) == 2000
