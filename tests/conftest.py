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

#: modules that `make test` runs alone, after the parallel part: they stop or kill processes or
#: measure how a consumer keeps up, so a loaded neighbour changes them (the sweep tests that start
#: a dask cluster are marked serial one by one in tests/test_sweep.py)
SERIAL_MODULES = {"test_ros_backlog.py", "test_ros_kills.py", "test_ros_fuzz.py"}


def pytest_collection_modifyitems(config, items):
    for item in items:
        if item.path.name in SERIAL_MODULES or item.get_closest_marker("realtime"):
            item.add_marker(pytest.mark.serial)
