"""The ROS 2 tests: a real ROS 2 graph (rclpy over Fast DDS, confined to loopback) and real
fleet processes. They need the [ros2] extra, which ./run-tests installs: CI runs them."""

import itertools
import os

import pytest

try:  # never a silent skip: ./run-tests installs the [ros2] extra, so its absence is a broken install
    import rclpy  # noqa: F401
except ImportError as exc:
    raise pytest.UsageError(f"tests/ros2 need the [ros2] extra (pip install -e '.[ros2]'; ./run-tests installs it): "
                            f"{exc}") from None

# each pytest-xdist worker draws from a range of its own: gw0 from 40, gw1 from 70, ...
_WORKER = int(os.environ.get("PYTEST_XDIST_WORKER", "gw0").removeprefix("gw") or 0)
_DOMAINS_EACH = 30
_base = int(os.environ.get("FLEET_TEST_ROS_DOMAIN", "40")) + _DOMAINS_EACH * _WORKER
_domains = itertools.count()


@pytest.fixture
def domain_id() -> int:
    """A ROS domain of the test's own (a test's leftovers never talk to the next one, nor do two
    workers' tests talk to each other)."""
    return _base + next(_domains) % _DOMAINS_EACH


def pytest_collection_modifyitems(items):
    # `alone` unless marked `untimed`: no ROS 2 world runs, so CPU-bound tests beside it change nothing
    for item in items:
        if "/tests/ros2/" in str(item.fspath):
            if item.get_closest_marker("untimed") is None:
                item.add_marker(pytest.mark.alone)
            item.add_marker(pytest.mark.integration)
