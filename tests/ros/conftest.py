"""Fixtures of the ROS tests. The network-safe environment is set at import
(before any test module imports rclpy): see ros_helpers.setup_env().

Every test here is marked ``ros`` (``pytest -m "not ros"`` leaves them out). Without ROS 2
(rclpy, the rollnoise_interfaces build, the bag libraries of the ``ros`` extra) each module
here is skipped as a whole, with the reason, instead of failing at import: ``pip install .``
and ``pytest`` pass on a machine without ROS."""

import importlib.util
import os
import sys
from pathlib import Path

sys.path.insert(0, os.path.dirname(__file__))
import ros_helpers  # noqa: E402

ros_helpers.setup_env()

import pytest  # noqa: E402

HERE = Path(__file__).resolve().parent
_NEEDED = ("rclpy", "rollnoise_interfaces", "mcap", "rosbags")
MISSING = [m for m in _NEEDED if importlib.util.find_spec(m) is None]


class _RosMissing(pytest.Module):
    """A test module that cannot run here: reported as one skip."""

    def collect(self):
        pytest.skip(f"ROS 2 is not installed (no {', '.join(MISSING)}); see docs/ROS.md")


def pytest_pycollect_makemodule(module_path, parent):
    if MISSING and module_path.name.startswith("test_"):
        return _RosMissing.from_parent(parent, path=module_path)
    return None


def pytest_collection_modifyitems(config, items):
    for item in items:
        if HERE in Path(item.path).parents:
            item.add_marker(pytest.mark.ros)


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
        # pytest shows this only for a failed test: what every process of it said last
        print(f"--- {p.name} (pid {p.p.pid}, exit {p.p.returncode}), its last 80 lines:")
        print("\n".join(p.lines[-80:]))


def pytest_report_header(config):
    return (
        f"ROS test env: ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID')} "
        f"ROS_AUTOMATIC_DISCOVERY_RANGE={os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE')} "
        f"ROS_LOG_DIR={os.environ.get('ROS_LOG_DIR')}"
    )
