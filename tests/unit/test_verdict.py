"""The one verdict of a run (fleet.run.verdict.decide): pure logic, pinned case by case."""

from __future__ import annotations

import numpy as np

from fleet.analysis.report import holes
from fleet.run.verdict import decide, verdict_lines


def test_a_clean_finished_run_passes_with_exit_0():
    v = decide("finished", "circle", True, [])
    assert v == {"passed": True, "verdict": "passed", "failures": [], "exit_code": 0}
    assert verdict_lines(v) == ["verdict    PASSED"]


def test_any_failure_fails_even_without_a_criterion():
    v = decide("finished", "none", True, ["the recording misses 29 of the 601 ticks the tracker ran"])
    assert v["passed"] is False and v["verdict"] == "failed" and v["exit_code"] == 1
    assert verdict_lines(v)[0] == "FAILED     the recording misses 29 of the 601 ticks the tracker ran"


def test_an_interrupted_run_never_passed():
    for criterion, formed in (("none", True), ("circle", True), ("circle", False)):
        v = decide("interrupted", criterion, formed, [])
        assert v["passed"] is False and v["verdict"] == "interrupted" and v["exit_code"] == 130


def test_a_formation_not_reached_is_a_failure_named_as_such():
    v = decide("finished", "parallel", False, [])
    assert v["exit_code"] == 1 and v["failures"] == [
        "the parallel formation was not reached and held (criterion.kind parallel)"]
    assert decide("passed", "circle", True, [])["passed"] is True  # stop_on_pass ends well


def test_an_early_end_is_a_failure_once():
    v = decide("tracker-gone", "none", True, [])
    assert v["failures"] == ["the run ended early: tracker gone"]
    v = decide("router-died", "none", True, ["router died", "router died"])
    assert v["failures"] == ["router died"]  # said once, not again as an early end


def test_holes_are_gaps_over_one_and_a_half_periods():
    t = np.arange(0, 10.0, 0.05)
    assert holes(t) == []
    cut = np.concatenate([t[:100], t[130:]])  # 1.5 s of ticks missing at t = 4.95
    (start, length), = holes(cut)
    assert start == cut[99] and abs(length - 1.55) < 1e-9


def test_the_tick_book_names_the_ticks_the_recording_lacks_and_waits_for_the_last():
    import threading

    from fleet.run.ticks import TickBook

    b = TickBook(400)
    for seq in (0, 1, 2, 5, 6, 9):
        b.on_clock(seq, seq * 0.05)
    assert b.missing(10) == [(3, 4), (7, 8)]
    assert not b.wait_ticks(10, 0.01)
    late = threading.Thread(target=lambda: [b.on_clock(s, s * 0.05) for s in (3, 4, 7, 8)])
    late.start()
    assert b.wait_ticks(10, 10.0) and b.missing(10) == []
    late.join()
    assert b.recorded() == [(0, 9)]


def test_the_tick_book_waits_for_the_answers_to_the_last_tick():
    import threading

    from fleet.run.ticks import TickBook

    b = TickBook(400)
    b.on_cmd("r1", 2, 0.1)
    assert b.wait_answered(2, ["r1"], 0.01) and not b.wait_answered(2, ["r1", "r2"], 0.01)
    late = threading.Thread(target=b.on_cmd, args=("r2", 2, 0.1))
    late.start()
    assert b.wait_answered(2, ["r1", "r2"], 10.0)
    late.join()


def test_the_tick_book_keeps_one_bit_a_tick_and_ignores_ticks_off_the_runs_clock():
    """The hour-long run found the supervisor growing with every tick (a set of ints): the
    ticks are a bitmap sized by the run's own clock, whatever the clock topic carries."""
    from fleet.run.ticks import TickBook

    b = TickBook(72001)
    assert len(b._ticks) <= 3600 * 20 // 8 + 2  # 9 kB for an hour at 20 Hz
    for seq in (0, 1, 1, 72000, 72001, 72002, 10**9, 2.5, None, -1):
        b.on_clock(seq, 0.0)
    assert b.n_ticks == 4  # 0, 1, 72000 and 72001 (the last tick); the repeat and the rest are not ticks
    assert b.missing(3) == [(2, 2)]


def test_a_command_gap_is_measured_by_when_the_command_reached_the_recording():
    """A backlog answered in a burst after a stall is no answer in its time: a command that
    arrives after newer ticks counts at the newest tick recorded."""
    from fleet.run.ticks import TickBook

    b = TickBook(400)
    for k in range(3):
        b.on_clock(k, k * 0.05)
        b.on_cmd("r1", k, k * 0.05)
    for k in range(3, 40):  # two seconds of ticks without an answer
        b.on_clock(k, k * 0.05)
    for k in range(3, 40):  # then all the answers at once
        b.on_cmd("r1", k, k * 0.05)
    assert b.gaps(1.0) == {"r1": 1.85}
    assert b.gaps(2.0) == {}
