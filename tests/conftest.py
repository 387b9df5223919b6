"""Session-wide test settings: rail tables are cached in a temporary directory (never in the
user's ~/.cache), shared by every test of the session and its xdist workers, or by both parts
of `make test` when it sets ROLLNOISE_CACHE itself."""

import atexit
import os
import shutil
import tempfile

if "ROLLNOISE_CACHE" not in os.environ:  # the workers inherit the controller's
    _CACHE = tempfile.mkdtemp(prefix="rollnoise-test-cache-")
    os.environ["ROLLNOISE_CACHE"] = _CACHE
    atexit.register(shutil.rmtree, _CACHE, ignore_errors=True)

import pytest  # noqa: E402

#: modules that `make test` runs by themselves, after the parallel part (two at a time; the
#: real-time ones alone): they stop or kill processes or measure how a consumer keeps up, so a
#: CPU-bound neighbour changes them (the sweep tests that start a dask cluster are marked serial
#: one by one in tests/test_sweep.py)
SERIAL_MODULES = {"test_ros_backlog.py", "test_ros_kills.py", "test_ros_fuzz.py"}


#: the longest modules, longest first (worker-seconds in a fresh-clone run: test_ros_up 51,
#: test_trackside 42, ... test_ros_args_errors 11), and of the serial part (kills 46, fuzz 13,
#: backlog 39, sweep 22). They are collected first, so that the two workers of `make test` end
#: together: an xdist worker holds its next two modules, so a long module near the end leaves
#: the other worker idle (45 s of 262 s once; `make test` keeps this order with
#: --no-loadscope-reorder, where xdist would order the modules by their number of tests). A
#: worker with at most two tests pending takes the next module at once, so the fuzz module (one
#: test) takes the third, the backlog, with it. Only the order changes, not what runs.
LONGEST = (
    "test_ros_up.py", "test_trackside.py", "test_ros_cli_errors.py", "test_supportfaults.py",
    "test_ros_train.py", "test_ros_detector.py", "test_harmonic.py", "test_ros_simulator.py",
    "test_variability.py", "test_ros_record_replay.py", "test_ros_microphone.py",
    "test_ros_run.py", "test_ros_args_errors.py",
)  # fmt: skip
LONGEST_SERIAL = ("test_ros_kills.py", "test_ros_fuzz.py", "test_ros_backlog.py", "test_sweep.py")


def pytest_collection_modifyitems(config, items):
    for item in items:
        if item.path.name in SERIAL_MODULES or item.get_closest_marker("realtime"):
            item.add_marker(pytest.mark.serial)
    ranks = ({n: k for k, n in enumerate(LONGEST)}, {n: k for k, n in enumerate(LONGEST_SERIAL)})

    def rank(item):
        order = ranks[item.get_closest_marker("serial") is not None]
        return order.get(item.path.name, len(order))

    items.sort(key=rank)  # stable: a module's tests of either part stay together
