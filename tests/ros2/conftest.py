"""The ROS 2 tests: a real ROS 2 graph (rclpy over Fast DDS, confined to loopback) and real
fleet processes. They need the [ros2] extra, which ./run-tests installs: CI runs them."""

import itertools
import os

import pytest

pytestmark = [pytest.mark.integration, pytest.mark.alone]
_domains = itertools.count(int(os.environ.get("FLEET_TEST_ROS_DOMAIN", "40")))


@pytest.fixture
def domain_id() -> int:
    """A ROS domain of the test's own (a test's leftovers never talk to the next one)."""
    return next(_domains)


def pytest_collection_modifyitems(items):
    for item in items:
        if "/tests/ros2/" in str(item.fspath):
            item.add_marker(pytest.mark.alone)
            item.add_marker(pytest.mark.integration)
