"""Recordings read back by the docs/design.md contract alone, and recovery of cut-short files."""

import json
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from mcap.reader import make_reader

from fleet.config_io import parse_experiment
from fleet.analysis.recording import write_sim_result
from fleet.analysis.reading import iter_messages, read_metadata, recover
from fleet.sim import simulate
from tests.conftest import experiment
from tests.foxglove_decode import message_class, yaw

ROOT = Path(__file__).resolve().parents[2]


def read_contract(path):
    """What a foreign tool would do: truth channels + fleet.config metadata, json decode."""
    with open(path, "rb") as f:
        reader = make_reader(f)
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        truth = {}
        for schema, channel, message in reader.iter_messages():
            if channel.topic.startswith("/"):
                continue  # viewer channels: not the contract's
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


KILLED_WRITER = """
import json, os, signal, sys
from fleet.analysis.recording import RecordingWriter
w = RecordingWriter(sys.argv[1], {"json": "{}", "version": "x"}, flush_s=1e9)
for k in range(3000):
    w.write("fleet/t/robot/a/truth", json.dumps({"t": k, "x": 0, "y": 0, "theta": 0}).encode(), k)
    if k == 1999:
        w.flush()
os.kill(os.getpid(), signal.SIGKILL)  # no finish(): the open chunk is lost
"""


def test_cut_short_file_is_readable_and_recoverable(tmp_path):
    path = tmp_path / "cut.mcap"
    proc = subprocess.run([sys.executable, "-c", KILLED_WRITER, str(path)], cwd=ROOT)
    assert proc.returncode == -signal.SIGKILL
    assert not path.exists()
    killed = tmp_path / "cut.mcap.part"
    msgs = list(iter_messages(killed))
    assert len(msgs) == 2000  # everything up to the last flush
    assert read_metadata(killed)["version"] == "x"
    counts = recover(killed, tmp_path / "fixed.mcap")
    assert counts["messages"] >= 2000
    with open(tmp_path / "fixed.mcap", "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        assert sum(1 for _ in reader.iter_messages(topics=["fleet/t/robot/a/truth"])) == 2000


def test_sim_file_has_the_viewer_channels_on_a_sim_time_timeline(tmp_path):
    exp = parse_experiment(experiment(duration_s=6.0))
    res = simulate(exp)
    path = write_sim_result(res, tmp_path / "run.mcap")
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        names = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
        assert names["/tf"] == "foxglove.FrameTransforms" and names["/scene"] == "foxglove.SceneUpdate"
        assert names["/log"] == "foxglove.Log"
        stats = summary.statistics
        assert stats.message_start_time > 1e18  # a real date, not the 1970 epoch
        assert (stats.message_end_time - stats.message_start_time) / 1e9 == pytest.approx(6.0, abs=1e-6)
        tf_class = truth_at = None
        truth_at = {}
        for schema, channel, m in reader.iter_messages(topics=["fleet/t/robot/r2/truth"]):
            truth_at[m.log_time] = json.loads(m.data)
        frames = 0
        for schema, channel, m in reader.iter_messages(topics=["/tf"]):
            tf_class = tf_class or message_class(schema.name, schema.data)
            for tr in tf_class.FromString(m.data).transforms:
                if tr.child_frame_id == "r2":
                    truth = truth_at[m.log_time]  # the frame is the truth of its own tick
                    assert (tr.translation.x, tr.translation.y) == (truth["x"], truth["y"])
                    assert yaw(tr.rotation) == pytest.approx(truth["theta"], abs=1e-9)
                    frames += 1
        assert frames >= 6.0 * 10  # 10 frames a sim second
        logs = [m for _s, _c, m in reader.iter_messages(topics=["/log"])]
        assert len(logs) == 2  # the sim's start and end


def test_analysis_reads_only_the_contract(tmp_path):
    """The viewer channels change nothing analysis reports."""
    from fleet.analysis.report import analyze
    from fleet.analysis.summary import evaluate

    exp = parse_experiment(experiment(duration_s=20.0))
    res = simulate(exp)
    direct = evaluate(res.exp, res.t, res.xy, res.theta)
    read = analyze(write_sim_result(res, tmp_path / "run.mcap"))
    assert read["passed"] == direct["passed"]
    assert read["final"] == pytest.approx(direct["final"])
