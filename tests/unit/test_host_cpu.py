"""The run report's host line: the CPU this host's hypervisor took during a realtime run."""

from fleet.run import host_cpu, verdict


def _stat(tmp_path, *jiffies):
    p = tmp_path / "stat"
    p.write_text("cpu  " + " ".join(map(str, jiffies)) + " 0 0\ncpu0 1 2 3 4 5 6 7 8 0 0\nintr 5\n")
    return p


def test_steal_and_busy_are_shares_of_all_cpu_time_between_two_snapshots(tmp_path):
    a = host_cpu.snapshot(_stat(tmp_path, 100, 0, 50, 800, 10, 0, 5, 35))
    b = host_cpu.snapshot(_stat(tmp_path, 400, 0, 150, 1000, 10, 0, 15, 235))  # +300 +0 +100 +200 +0 +0 +10 +200
    got = host_cpu.between(a, b)
    assert got == {"steal_frac": 200 / 810, "busy_frac": 410 / 810}


def test_no_proc_stat_or_a_line_it_cannot_read_gives_none(tmp_path):
    assert host_cpu.snapshot(tmp_path / "absent") is None
    (tmp_path / "odd").write_text("intr 1 2 3\n")
    assert host_cpu.snapshot(tmp_path / "odd") is None
    (tmp_path / "short").write_text("cpu 1 2 3\n")
    assert host_cpu.snapshot(tmp_path / "short") is None
    a = host_cpu.snapshot(_stat(tmp_path, *range(8)))
    assert host_cpu.between(None, a) is None and host_cpu.between(a, None) is None
    assert host_cpu.between(a, a) is None  # no time passed
    assert host_cpu.between(a, tuple(v - 1 for v in a)) is None  # a counter went back (another boot)


def test_the_realtime_report_says_what_the_hypervisor_took():
    observed = {"ticks_recorded": 10, "ticks_run": 10, "missed_frac": 0.11, "faults": [], "link_gaps_s": {},
                "tracking_error": {}, "host_cpu": {"steal_frac": 0.352, "busy_frac": 0.61}}
    lines = verdict.report_lines(observed, {}, 0.5)
    assert "host       this host's CPUs 61 % busy, 35.2 % taken by the hypervisor (steal) during the run" in lines
    assert not any(line.startswith("host") for line in verdict.report_lines({**observed, "host_cpu": None}, {}, 0.5))


def test_this_host_reports_its_cpu():
    assert host_cpu.snapshot() is not None  # CI and this machine are Linux: the line is there to judge a run by
