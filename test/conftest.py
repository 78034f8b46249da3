"""Test-suite wiring: DDS isolation per test process, the ``slow`` and ``soak`` markers,
and ``ros`` on every test under test/integration/.

Every test process (the main one and each pytest-xdist worker) holds its own
ROS_DOMAIN_ID, taken with an exclusive lock file so that concurrent test runs on
the same machine never share a domain, and discovery is limited to loopback
(ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST). Child processes the tests start
inherit both through os.environ.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parent.parent
if str(REPO_ROOT) not in sys.path:
    sys.path.insert(0, str(REPO_ROOT))


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption("--run-slow", action="store_true", help="also run tests marked slow")
    parser.addoption("--run-soak", action="store_true", help="also run tests marked soak")


def pytest_configure(config: pytest.Config) -> None:
    from rig_ros.ros_domains import reserve_domain_id

    # 1-100; loops started by hand (rig_bringup, rigctl demo) take no lock but sit on the
    # environment file's per-user default, 215-232 (scripts/setup.sh), out of this range
    domain_id = reserve_domain_id()
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ["ROS_DOMAIN_ID"] = str(domain_id)
    os.environ.setdefault("MPLBACKEND", "Agg")


INTEGRATION = Path(__file__).resolve().parent / "integration"


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    # test/integration/ runs real nodes over real DDS: marked ros by directory, so
    # -m "not ros" runs test/unit and test/studies without the ROS workspace
    for item in items:
        if INTEGRATION in Path(str(item.path)).resolve().parents:
            item.add_marker(pytest.mark.ros)
    skips = {
        "slow": pytest.mark.skip(reason="slow study: run with --run-slow (CI does)"),
        "soak": pytest.mark.skip(reason="30-minute soak: run with --run-soak -m soak (CI does)"),
    }
    for marker, skip in skips.items():
        if config.getoption(f"--run-{marker}"):
            continue
        for item in items:
            if marker in item.keywords:
                item.add_marker(skip)


@pytest.fixture
def ros_env() -> dict[str, str]:
    """Environment for child processes: this process's isolated DDS settings."""
    env = dict(os.environ)
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    env["PYTHONUNBUFFERED"] = "1"
    return env


@pytest.fixture
def watcher():
    """A loop Watcher (test/ros_peers/loop.py) in an rclpy context of its own, for one test
    of the ROS loop (test_ros_loop.py, test_ros_faults.py)."""
    import rclpy

    from test.ros_peers.loop import Watcher

    rclpy.init()
    watch = Watcher()
    yield watch
    watch.close()
    rclpy.try_shutdown()
