"""The recorder under a burst and a slow disk: nothing lost, bytes as sent."""

import time

import zenoh

from mcap.reader import make_reader

from fleet.wire import keys
from fleet.run.recorder.writer import Recorder

RUN = "it"


def test_burst_into_a_slow_writer_loses_nothing(stack, tmp_path):
    sup = stack.open("supervisor")
    rec = Recorder(sup, RUN, tmp_path / "burst.mcap", {"json": "{}", "version": "t"})
    write = rec.writer.write

    def slow_write(*a, **kw):  # a disk that takes 0.3 ms a message (busy, not a sleep)
        end = time.perf_counter() + 3e-4
        while time.perf_counter() < end:
            pass
        write(*a, **kw)

    rec.writer.write = slow_write
    tr = stack.open("tracker")
    # BLOCK, as the tracker and agents publish: with zenoh's default (DROP) a publisher under
    # load drops its own puts after 1 ms in a full queue, whatever the recorder does
    pubs = [tr.declare_publisher(keys.pose(RUN, f"r{i}"), congestion_control=zenoh.CongestionControl.BLOCK)
            for i in range(1, 6)]
    n = 3000
    payloads = [f'{{"seq": {k}}}'.encode() for k in range(n)]
    for k, p in enumerate(payloads):  # as fast as the publisher can go
        pubs[k % 5].put(p)
    assert rec.wait_received(n, 60)
    assert rec.max_backlog > 100  # the burst did queue up behind the slow writer
    path = rec.close()
    with open(path, "rb") as f:
        got = [m.data for _s, c, m in make_reader(f).iter_messages(log_time_order=False) if not c.topic.startswith("/")]
    assert sorted(got) == sorted(payloads)

