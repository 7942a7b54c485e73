"""No file fools the analysis: cut, damaged, recovered and hostile recordings, each made here
from a real fleet sim recording, with the verdict and exit code a user sees."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from fleet.analysis.report import analyze
from fleet.errors import RecordingError

ROOT = Path(__file__).resolve().parents[2]


def fleet(*args):
    return subprocess.run([sys.executable, "-m", "fleet", *map(str, args)], capture_output=True, text=True, cwd=ROOT)


@pytest.fixture(scope="module")
def good(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("good") / "quick.mcap"
    done = fleet("sim", ROOT / "configs" / "quick_circle.yaml", "--out", path)
    assert done.returncode == 0, done.stdout + done.stderr
    return path


def chunk_starts(path: Path) -> list[int]:
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader

    out, pos = [], 8
    with open(path, "rb") as f:
        for rec in StreamReader(f, emit_chunks=True).records:
            start, pos = pos, f.tell()
            if isinstance(rec, Chunk):
                out.append(start)
    return out


def test_a_whole_recording_passes(good):
    done = fleet("analyze", good, "--no-plots")
    assert done.returncode == 0 and "verdict    PASSED" in done.stdout, done.stdout
    js = json.loads(fleet("analyze", good, "--no-plots", "--json").stdout)
    assert js["file"] == "quick.mcap" and js["file_state"]["state"] == "whole"  # a name, not this machine's path


@pytest.mark.parametrize("fraction", [0.5, 0.9, 0.99])
def test_a_cut_copy_is_incomplete_never_passed(good, tmp_path, fraction):
    data = good.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[:int(len(data) * fraction)])
    done = fleet("analyze", cut, "--no-plots")
    assert done.returncode == 1, done.stdout + done.stderr
    assert "verdict    INCOMPLETE (" in done.stdout and "PASSED" not in done.stdout.split("criterion")[-1], done.stdout
    js = json.loads(fleet("analyze", cut, "--no-plots", "--json").stdout)
    assert js["verdict"] == "incomplete" and js["passed"] is False and js["file_state"]["state"] == "incomplete"
    assert "cut short" in js["verdict_detail"]


def test_a_byte_flipped_in_a_chunk_is_damaged(good, tmp_path):
    data = bytearray(good.read_bytes())
    start = chunk_starts(good)[1]
    data[start + 2000] ^= 0x5A
    bad = tmp_path / "flipped.mcap"
    bad.write_bytes(bytes(data))
    done = fleet("analyze", bad, "--no-plots")
    assert done.returncode == 1, done.stdout + done.stderr
    assert f"verdict    DAMAGED (chunk at byte {start:,}".replace(",", " ") in done.stdout, done.stdout
    # the chunks before and after the damaged one are read (mcap's indexed reader gave up on all)
    whole, damaged = analyze(good), analyze(bad)
    assert damaged["t_end"] == whole["t_end"] and 0 < damaged["samples"] < whole["samples"]
    assert damaged["passed"] is False and damaged["exit_code"] == 1


def test_a_byte_flipped_anywhere_else_is_damaged_too(good, tmp_path):
    data = good.read_bytes()
    for at in (len(data) - 200, 100, chunk_starts(good)[1] - 20):  # the summary, the metadata, an index
        b = bytearray(data)
        b[at] ^= 0xFF
        bad = tmp_path / f"flip{at}.mcap"
        bad.write_bytes(bytes(b))
        done = fleet("analyze", bad, "--no-plots")
        assert done.returncode in (1, 2) and "PASSED" not in done.stdout and "Traceback" not in done.stderr, at


def hostile(tmp_path: Path, text: str, name: str = "hostile.mcap") -> Path:
    """A well-formed MCAP holding only a fleet.config record with this JSON text."""
    from mcap.writer import Writer

    path = tmp_path / name
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        w.add_metadata("fleet.config", {"json": text, "version": "1"})
        w.finish()
    return path


@pytest.mark.parametrize("text", ["[" * 100_000, "{" * 5000 + "}" * 5000, '{"experiment": 1e999}', "null"])
def test_hostile_metadata_is_one_line_exit_2(tmp_path, text):
    path = hostile(tmp_path, text)
    for extra in ((), ("--json",)):
        done = fleet("analyze", path, "--no-plots", *extra)
        assert done.returncode == 2, done.stderr
        assert "Traceback" not in done.stderr and len(done.stderr.strip().splitlines()) == 1, done.stderr
        assert str(path) in done.stderr


def test_recover_of_nothing_is_exit_1(good, tmp_path):
    tenth = tmp_path / "tenth.mcap"
    tenth.write_bytes(good.read_bytes()[:3000])  # the header, the metadata and the attachment: no message
    done = fleet("recover", tenth, "--out", tmp_path / "r.mcap")
    assert done.returncode == 1 and len(done.stderr.strip().splitlines()) == 1 and "Traceback" not in done.stderr
    assert not (tmp_path / "r.mcap").exists()
    meta_only = hostile(tmp_path, '{"experiment": {}}')
    done = fleet("recover", meta_only, "--out", tmp_path / "r2.mcap")
    assert done.returncode == 1, done.stdout + done.stderr


def test_a_recovered_file_is_whole_and_still_ends_early(good, tmp_path):
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(good.read_bytes()[:int(good.stat().st_size * 0.6)])
    assert fleet("recover", cut, "--out", tmp_path / "rec.mcap").returncode == 0
    js = json.loads(fleet("analyze", tmp_path / "rec.mcap", "--no-plots", "--json").stdout)
    assert js["file_state"]["state"] == "whole"
    assert js["verdict"] == "incomplete" and js["verdict_detail"].startswith("the file ends at t = ")


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.floats(0.0, 1.0))
def test_a_cut_at_any_offset_never_passes(good, tmp_path, fraction):
    data = good.read_bytes()
    n = int(len(data) * fraction)
    path = tmp_path / f"cut{n}.mcap"
    path.write_bytes(data[:n])
    try:
        s = analyze(path)
    except RecordingError:
        return  # nothing to judge: exit 2, never PASSED
    assert s["passed"] is (n == len(data)), (n, s["verdict"])



@pytest.mark.parametrize("make", ["empty", "random", "text", "directory", "1e308", "no-truth"])
def test_files_that_were_never_recordings_are_one_line_exit_2(good, tmp_path, make):
    import os

    path = tmp_path / f"{make}.mcap"
    if make == "empty":
        path.write_bytes(b"")
    elif make == "random":
        path.write_bytes(os.urandom(4096))
    elif make == "text":
        path.write_text("not an mcap\n" * 50)
    elif make == "directory":
        path.mkdir()
    elif make == "1e308":
        meta = json.loads(_read_meta(good))
        meta["experiment"]["duration_s"] = 1e308
        path = hostile(tmp_path, json.dumps(meta), "1e308.mcap")
    else:  # the good file's metadata, no message at all
        path = hostile(tmp_path, _read_meta(good), "no-truth.mcap")
    done = fleet("analyze", path, "--no-plots")
    assert done.returncode == 2, (make, done.stdout, done.stderr)
    err = done.stderr.strip()
    assert "Traceback" not in err and len(err.splitlines()) == 1 and str(path) in err, err


def _read_meta(path: Path) -> str:
    from fleet.analysis.reading import read_metadata

    return read_metadata(path)["json"]


def _mcap_reference(path: Path):
    """What mcap's own StreamReader reads of a file: (topic, log time, payload) of every message
    of an intact chunk, as fleet read them before fleet.analysis.mcap_stream, and how it ends."""
    from mcap.records import Channel, Chunk, Message
    from mcap.stream_reader import StreamReader, breakup_chunk

    topics, out = {}, []
    with open(path, "rb") as f:
        try:
            for rec in StreamReader(f, skip_magic=False, emit_chunks=True).records:
                try:
                    inner = breakup_chunk(rec, validate_crc=True) if isinstance(rec, Chunk) else [rec]
                except Exception:  # noqa: BLE001 - a damaged chunk: the next one
                    continue
                for r in inner:
                    if isinstance(r, Channel):
                        topics.setdefault(r.id, r.topic)
                    elif isinstance(r, Message) and r.channel_id in topics:
                        out.append((topics[r.channel_id], r.log_time, r.data))
        except Exception:  # noqa: BLE001 - the cut, or a record that does not parse
            pass
    return out


@pytest.mark.parametrize("damage", ["none", "cut", "chunk", "index"])
def test_the_fast_stream_reads_what_mcaps_reader_reads(good, tmp_path, damage):
    """fleet.analysis.mcap_stream frames records with struct instead of mcap's field-by-field
    reader (5x faster): on a whole file, a cut one and damaged ones it must yield the same
    messages, and judge the file as before."""
    from fleet.analysis.reading import _iter_raw
    from fleet.analysis.wholeness import file_state

    data = bytearray(good.read_bytes())
    starts = chunk_starts(good)
    if damage == "cut":
        data = data[:int(len(data) * 0.6)]
    elif damage == "chunk":
        data[starts[1] + 500] ^= 0x21
    elif damage == "index":
        data[starts[1] - 20] ^= 0xFF  # in the message index of the chunk before
    path = tmp_path / f"{damage}.mcap"
    path.write_bytes(bytes(data))
    with open(path, "rb") as f:  # the summary's channels first, as _iter_raw takes them
        from mcap.reader import make_reader
        try:
            known = {c: ch.topic for c, ch in make_reader(f).get_summary().channels.items()}
        except Exception:  # noqa: BLE001
            known = {}
    ours = list(_iter_raw(path))
    ref = _mcap_reference(path)
    assert {t for t, _, _ in ours} <= set(known.values()) or not known
    assert ours == ref  # an index's damage loses no message; the data section's CRC tells it
    assert (damage in ("cut", "chunk")) == (len(ours) < len(_mcap_reference(good)))
    state = file_state(path)["state"]
    assert state == {"none": "whole", "cut": "incomplete", "chunk": "damaged", "index": "damaged"}[damage]
