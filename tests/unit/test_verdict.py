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


def test_progress_names_the_ticks_the_recording_lacks_and_waits_for_the_last():
    import threading

    from fleet.run.progress import Progress
    from fleet.wire import keys
    from fleet.wire.messages import Clock, encode
    from fleet.config_io import parse_experiment
    from tests.conftest import experiment

    p = Progress(parse_experiment(experiment()), "r")
    for seq in (0, 1, 2, 5, 6, 9):
        p.on_message(keys.clock("r"), encode(Clock(seq=seq, t=seq * 0.05)))
    assert p.missing_ticks(10) == [(3, 4), (7, 8)]
    assert not p.wait_recorded(10, 0.01)
    late = threading.Thread(target=lambda: [p.on_message(keys.clock("r"), encode(Clock(seq=s, t=s * 0.05)))
                                            for s in (3, 4, 7, 8)])
    late.start()
    assert p.wait_recorded(10, 10.0) and p.missing_ticks(10) == []
    late.join()


def test_progress_waits_for_the_answers_to_the_last_tick():
    import threading

    from fleet.config_io import parse_experiment
    from fleet.run.progress import Progress
    from fleet.wire import keys
    from fleet.wire.messages import Cmd, encode
    from tests.conftest import experiment

    p = Progress(parse_experiment(experiment()), "r")
    p.on_message(keys.cmd("r", "r1"), encode(Cmd(t=0.1, seq=2, v=0.1, omega=0.0)))
    assert p.wait_answered(2, ["r1"], 0.01) and not p.wait_answered(2, ["r1", "r2"], 0.01)
    late = threading.Thread(target=p.on_message, args=(keys.cmd("r", "r2"), encode(Cmd(t=0.1, seq=2, v=0.1, omega=0.0))))
    late.start()
    assert p.wait_answered(2, ["r1", "r2"], 10.0)
    late.join()


def test_progress_keeps_one_bit_a_tick_and_ignores_ticks_off_the_runs_clock():
    """The hour-long run found the supervisor growing with every tick (a set of ints): the
    ticks are a bitmap sized by the run's own clock, whatever the clock topic carries."""
    from fleet.config_io import parse_experiment
    from fleet.run.progress import Progress
    from fleet.wire import keys
    from fleet.wire.messages import Clock, encode
    from tests.conftest import experiment

    p = Progress(parse_experiment(experiment(duration_s=3600.0)), "r")
    assert len(p._ticks) <= 3600 * 20 // 8 + 2  # 9 kB for an hour at 20 Hz
    for seq in (0, 1, 1, 72000, 72001, 72002, 10**9):
        p.on_message(keys.clock("r"), encode(Clock(seq=seq, t=0.0)))
    assert p.recorded() == 4  # 0, 1, 72000 and 72001 (the last tick); the repeat and the rest are not ticks
    assert p.missing_ticks(3) == [(2, 2)]
