"""The bare loop's programs (bench.loop) run as the benchmarks start them: the ceiling the docs'
tables compare fleet with is measured by code that works."""

import math

import pytest

pytestmark = pytest.mark.integration


def test_the_bare_loop_runs_and_answers_every_tick():
    from bench.perf import bare_loop

    for how in ("callback", "recv"):
        rate, p50 = bare_loop(2, how, ticks=60)
        assert math.isfinite(rate) and rate > 0 and 0 < p50 < 1000, (how, rate, p50)


def test_the_bare_loop_doing_fleets_work_reports_every_role():
    from bench.roles import bare

    # /proc counts CPU in 10 ms clock ticks: 40 ticks of a 2-robot router (~0.4 ms each) can
    # read as none on a busy host; 300 give each role a dozen clock ticks or more
    out = bare(2, 300, work=True)
    for role in ("each agent", "tracker", "router", "supervisor", "recorder", "ticks/s", "recorder us/message"):
        assert math.isfinite(out[role]) and out[role] > 0, (role, out)
