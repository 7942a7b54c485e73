"""The supervisor's progress view: complete rows of truth judged at a low rate of sim time,
the tracker's error from the fused poses of the same tick, bad payloads counted."""

import math

import pytest

from fleet.config_io import parse_experiment
from fleet.run.progress import CHECK_EVERY_S, ERROR_EVERY_S, Progress
from fleet.wire import keys
from fleet.wire.messages import Event, Pose, Truth, encode
from tests.conftest import experiment

RUN = "r"


@pytest.fixture
def pr():
    return Progress(parse_experiment(experiment(criterion={"kind": "circle"})), RUN)


def feed_tick(pr, k, offset=0.0, truth_first=False):
    t = round(k * 0.05, 10)
    for i, rid in enumerate(pr.ids):
        truth = (keys.truth(RUN, rid), encode(Truth(t=t, x=float(i), y=0.0, theta=0.1, v=0.2, omega=0.1)))
        pose = (keys.pose(RUN, rid), encode(Pose(seq=k, t=t, x=float(i) + offset, y=0.0, theta=0.1)))
        for key, payload in ((truth, pose) if truth_first else (pose, truth)):
            pr.on_message(key, payload)
    return t


def test_a_complete_row_is_judged_and_the_picture_follows_it(pr):
    assert pr.latest_t is None
    feed_tick(pr, 0)
    assert pr.latest_t == 0.0 and pr.xy.shape == (len(pr.ids), 2)
    assert pr.xy[:, 0].tolist() == [float(i) for i in range(len(pr.ids))]
    # a row missing one robot is not judged
    pr.on_message(keys.truth(RUN, pr.ids[0]), encode(Truth(t=5.0, x=0.0, y=0.0, theta=0.0, v=0.2, omega=0.1)))
    assert pr.latest_t == 0.0


def test_rows_are_judged_at_the_check_rate_of_sim_time(pr):
    judged = set()
    for k in range(41):  # two seconds at 20 Hz
        t = feed_tick(pr, k)
        judged.add(pr.latest_t)
    assert pr.latest_t is not None and max(judged) == pytest.approx(2.0)
    # about one row in CHECK_EVERY_S / 0.05 is decoded, not every tick
    assert len(judged) <= 2.0 / CHECK_EVERY_S + 2
    assert t == 2.0


def test_the_tracking_error_is_the_fused_pose_against_truth_of_the_same_tick(pr):
    for k in range(0, 121, 4):  # 6 s of rows judged every 0.2 s: the error sampled once a second
        feed_tick(pr, k, offset=0.03)
    err = pr.tracking_error()
    assert err["samples"] == round(6.0 / ERROR_EVERY_S + 1) * len(pr.ids) and err["rms_xy_m"] == pytest.approx(0.03)
    assert err["rms_theta_deg"] == pytest.approx(0.0)


def test_a_malformed_truth_is_counted_and_never_raises(pr):
    bad = keys.truth(RUN, pr.ids[1])
    pr.on_message(bad, b'{"x": "nope"}')  # no t to file it under: decoded at once
    for i, rid in enumerate(pr.ids):  # a row whose one payload fails its model when judged
        payload = (b'{"ver":1,"t":1.0,"x":NaN}' if i == 2 else
                   encode(Truth(t=1.0, x=float(i), y=0.0, theta=0.0, v=0.2, omega=0.1)))
        pr.on_message(keys.truth(RUN, rid), payload)
    assert pr.malformed == {bad: 1, keys.truth(RUN, pr.ids[2]): 1}
    assert pr.latest_t is None  # that row was not taken for the picture
    assert not math.isnan(pr.tracking_error().get("rms_xy_m", 0.0))


def test_the_tracker_finished_event_ends_the_wait(pr):
    pr.on_message(keys.tracker_events(RUN), encode(Event(source="tracker", kind="finished", counts={"ticks": 7})))
    assert pr.tracker_done.is_set() and pr.tracker_final == {"ticks": 7}
    # an agent may not speak for the tracker
    p2 = Progress(pr.exp, RUN)
    p2.on_message(keys.robot_events(RUN, pr.ids[0]), encode(Event(source="tracker", kind="finished", counts={"a": 1})))
    assert not p2.tracker_done.is_set() and p2.agent_counts == {pr.ids[0]: {"a": 1}}
