"""How long a stop waits for a run's children before it kills them: a live world's tracker
is given what sending its stops may take, so its last zeros are never cut short."""

from pathlib import Path

from fleet.config.world import STOP_ACK_WAIT_S
from fleet.config_io import load_experiment
from fleet.run.context import stop_grace_s

CONFIGS = Path(__file__).parents[2] / "configs"


def test_a_sim_run_keeps_the_grace_it_was_given():
    exp = load_experiment(CONFIGS / "quick_circle.yaml")
    assert stop_grace_s(exp, 5.0, 5) == 5.0 and stop_grace_s(exp, 0.5, 50) == 0.5


def test_a_live_world_waits_for_every_stop_its_tracker_may_send():
    exp = load_experiment(CONFIGS / "ros2" / "fig08_testworld.yaml")
    repeats = exp.world.ros2.stop_repeats
    assert exp.world.ros2.stop_s(20) == repeats * 20 * STOP_ACK_WAIT_S
    assert stop_grace_s(exp, 5.0, 20) == repeats * 20 * STOP_ACK_WAIT_S + 3.0  # 12 s of stops at 3 repeats
    assert stop_grace_s(exp, 5.0, 5) >= repeats * 5 * STOP_ACK_WAIT_S + 3.0
    assert stop_grace_s(exp, 60.0, 5) == 60.0  # a longer grace asked for is kept
