"""Fixtures of the ROS tests. The network-safe environment is set at import
(before any test module imports rclpy): see ros_helpers.setup_env()."""

import os
import sys

sys.path.insert(0, os.path.dirname(__file__))
import ros_helpers  # noqa: E402

ros_helpers.setup_env()

import pytest  # noqa: E402


@pytest.fixture
def procs():
    """Start processes with procs.start(args, name); all are killed at teardown."""

    class _Procs(list):
        def start(self, args, name="proc", **kw):
            p = ros_helpers.Proc(args, name=name, **kw)
            self.append(p)
            return p

    started = _Procs()
    yield started
    for p in started:
        p.kill()


def pytest_report_header(config):
    return (
        f"ROS test env: ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID')} "
        f"ROS_AUTOMATIC_DISCOVERY_RANGE={os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE')} "
        f"ROS_LOG_DIR={os.environ.get('ROS_LOG_DIR')}"
    )
