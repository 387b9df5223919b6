# Single entry point. `make run` and `make test` set up everything they need.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
VENV_ABS = $(abspath $(VENV))
# one BLAS thread per process: the trackside sensors' pole fits (trackside.fit_poles) took
# 44-67 s each with threads competing on 2 busy cores against 0.65 s with one, and their last
# bits depend on the thread count (cached fits then repeat bit for bit)
export OPENBLAS_NUM_THREADS ?= 1
STAMP  := $(VENV)/.rollnoise-installed
PKG_STAMP := $(VENV)/.rollnoise-package
SOURCES := pyproject.toml setup.py setup.cfg package.xml resource/rollnoise_ros \
           $(wildcard ros_exec/*) \
           $(shell find rollnoise_core rollnoise_ros -name '*.py' -o -name '*.csv' -o -name '*.xml' 2>/dev/null)
OUT    ?= results
# `make run`: simulated seconds and pacing of `rollnoise up` (bag and PNG under bags/)
DURATION ?= 10
PACING   ?= realtime

# ROS 2 part (docs/ROS.md): Python deps from the ros-jazzy-* wheels, then the
# rosidl build of rollnoise_interfaces into the venv prefix.
DEPS_STAMP  := $(VENV)/.rollnoise-deps
IFACE_DIR   := rollnoise_interfaces
IFACE_BUILD := build/cmake-$(IFACE_DIR)
IFACE_STAMP := $(VENV)/.rollnoise-interfaces
IFACE_SRC   := $(IFACE_DIR)/CMakeLists.txt $(IFACE_DIR)/package.xml $(wildcard $(IFACE_DIR)/msg/*.msg) \
               $(IFACE_DIR)/cmake/wheel_include_fix.cmake
# tf2_msgs (only TFMessage) for /tf and /tf_static: the PyPI wheels lack it (ros_vendor/README.md)
TF_DIR      := ros_vendor/tf2_msgs
TF_BUILD    := build/cmake-tf2_msgs
TF_STAMP    := $(VENV)/.rollnoise-tf2-msgs
JS_DIR      := tests/ros/js
JS_STAMP    := $(VENV)/.rollnoise-js-client

.PHONY: run test test-fast validate lint boundscheck bench setup clean interfaces fd paper figures

# The virtual sensor: simulator + spectra + record (ROS 2, discovery kept on this
# machine unless ROS_AUTOMATIC_DISCOVERY_RANGE is set), summary, bag and PNG in bags/.
# The previous main job (the paper comparison) is `make paper`.
run: $(STAMP)
	$(VENV)/bin/rollnoise up --duration $(DURATION) --pacing $(PACING)

# the six paper cases in the frequency-domain model (PNG + JSON)
fd: $(STAMP)
	$(VENV)/bin/rollnoise predict --case all --out $(OUT)/fd

# the six paper cases in both models: figures + summary.json
paper: $(STAMP)
	$(VENV)/bin/rollnoise paper --out $(OUT)/paper

# regenerate the figures shown in README.md
figures: $(STAMP)
	$(VENV)/bin/rollnoise predict --case all --out docs/figures/fd
	$(VENV)/bin/rollnoise paper --out docs/figures/paper

# lint (ruff: rules and formatting in pyproject.toml), the numba kernels once with bounds
# checking (own numba cache, so that the checked builds never mix with the fast ones; own table
# cache, since its kernels build tables that differ in the last bits), then the whole suite:
# everything not marked `serial` on 2 pytest-xdist workers (each with its own ROS domain,
# tests/ros/ros_helpers.py), then the serial tests by themselves (stopped and killed processes,
# the sweep cluster: pyproject.toml's markers), two at a time, since they mostly wait on their
# processes, and last the tests of real-time pacing alone. (Two at a time was withdrawn once: on
# a slow host two kill tests failed, a simulator that outlived its launcher's SIGKILL, the
# symptom of a deadlock in its signal handler found and fixed after, and a replay killed after
# a fixed 1.5 s that had published only 9 chunks by then, a test now waiting for 20 chunks seen.)
# --dist loadfile keeps a module's tests on one worker (they share its module-level runs);
# --no-loadscope-reorder keeps the collection order, longest modules first (tests/conftest.py),
# instead of xdist's order by number of tests.
# Both parts share one temporary table cache (removed after).
# (The bounds-checked run beside the parallel part instead of before it was tried: 6:06-6:17
# for the parallel part against 4:24-5:24, so no gain on 2 cores.)
# The set-up's steps that do not depend on each other run side by side (make -j3): the
# bounds-checked kernels (one core; they need the package, not the ROS messages) beside the
# message builds and the kernels' compilation for the cache; the files they take are those
# with a `kernels` test (none of them imports the ROS side). They are compiled at LLVM's -O1
# (NUMBA_OPT=1): the bounds checks are put in before any optimisation, and on a cold cache the
# run takes 63 instead of 78 s. make -j3, so that they start as soon as the package is in,
# beside the two message builds (with -j2 they waited 14 s for a slot in a fresh clone).
KERNEL_TESTS := $(shell grep -l 'pytest.mark.kernels' tests/*.py)
BOUNDSCHECK = env -u ROLLNOISE_CACHE NUMBA_BOUNDSCHECK=1 NUMBA_OPT=1 NUMBA_CACHE_DIR=$(abspath build/numba-boundscheck) \
              $(VENV)/bin/pytest -q -p no:cacheprovider -m kernels $(KERNEL_TESTS)
test:
	$(MAKE) -j3 lint boundscheck setup
	cache=$$(mktemp -d /tmp/rollnoise-test-cache-XXXXXX); export ROLLNOISE_CACHE=$$cache; \
	$(VENV)/bin/pytest -q -n 2 --dist loadfile --no-loadscope-reorder --durations=12 -m "not serial and not validate" tests \
	&& $(VENV)/bin/pytest -q -n 2 --dist loadfile --no-loadscope-reorder --durations=6 -m "serial and not realtime and not validate" tests \
	&& $(VENV)/bin/pytest -q --durations=3 -m "realtime and not validate" tests; \
	rc=$$?; rm -rf $$cache; exit $$rc

# the physics checks that need long runs (pyproject.toml's `validate` marker; README, Validation)
validate: $(STAMP)
	$(VENV)/bin/pytest -q -n 2 --dist loadfile -m validate tests

# the core alone (no ROS, nothing slow), in parallel: a quick check while developing
test-fast: $(STAMP)
	$(VENV)/bin/pytest -q -n 2 -m "not ros and not slow and not serial and not validate" tests

boundscheck: $(PKG_STAMP)
	$(BOUNDSCHECK)

lint: $(DEPS_STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

bench: $(STAMP)
	for b in benchmarks/bench_*.py; do $(PY) $$b || exit 1; done

setup: $(STAMP)

interfaces: $(IFACE_STAMP)

$(PY):
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip

# Third-party dependencies (incl. dask and pyarrow for sweeps, the ROS wheels and the interface build set).
# Installing `.` here also pulls the project's own dependencies; the project
# itself is (re)installed by $(STAMP) below.
$(DEPS_STAMP): pyproject.toml | $(PY)
	$(PY) -m pip install -q '.[test,sweep,ros,ros-build]'
	touch $@

# rosidl build of the message package into the venv prefix (docs/ROS.md, "A. PyPI virtual environment", step 2).
# AMENT_PREFIX_PATH is needed at build time (rosidl finds its typesupports in
# the ament index). Incremental: only reruns when a .msg/CMake/package file changes.
$(IFACE_STAMP): $(IFACE_SRC) | $(DEPS_STAMP)
	AMENT_PREFIX_PATH=$(VENV_ABS) cmake -S $(IFACE_DIR) -B $(IFACE_BUILD) \
	  -DCMAKE_INSTALL_PREFIX=$(VENV_ABS) -DCMAKE_PREFIX_PATH=$(VENV_ABS) \
	  -DPython3_EXECUTABLE=$(VENV_ABS)/bin/python -DBUILD_TESTING=OFF \
	  -DCMAKE_BUILD_TYPE=Release --log-level=WARNING > $(IFACE_BUILD).log 2>&1 \
	  || { cat $(IFACE_BUILD).log; exit 1; }
	AMENT_PREFIX_PATH=$(VENV_ABS) cmake --build $(IFACE_BUILD) -j2 >> $(IFACE_BUILD).log 2>&1 \
	  || { tail -50 $(IFACE_BUILD).log; exit 1; }
	cmake --install $(IFACE_BUILD) >> $(IFACE_BUILD).log 2>&1 || { tail -20 $(IFACE_BUILD).log; exit 1; }
	$(PY) -c "from rollnoise_interfaces.msg import VibrationChunk, Spectrum, Scenario"
	touch $@

# tf2_msgs into the venv prefix, the same way, unless the venv has it already.
$(TF_STAMP): $(TF_DIR)/CMakeLists.txt $(TF_DIR)/package.xml $(TF_DIR)/msg/TFMessage.msg | $(DEPS_STAMP)
	mkdir -p build
	if ! $(PY) -c "import tf2_msgs.msg" 2>/dev/null || [ -f $(TF_BUILD)/install_manifest.txt ]; then \
	  AMENT_PREFIX_PATH=$(VENV_ABS) cmake -S $(TF_DIR) -B $(TF_BUILD) \
	    -DCMAKE_INSTALL_PREFIX=$(VENV_ABS) -DCMAKE_PREFIX_PATH=$(VENV_ABS) \
	    -DPython3_EXECUTABLE=$(VENV_ABS)/bin/python -DBUILD_TESTING=OFF \
	    -DCMAKE_BUILD_TYPE=Release --log-level=WARNING > $(TF_BUILD).log 2>&1 \
	    || { cat $(TF_BUILD).log; exit 1; }; \
	  AMENT_PREFIX_PATH=$(VENV_ABS) cmake --build $(TF_BUILD) -j2 >> $(TF_BUILD).log 2>&1 \
	    || { tail -50 $(TF_BUILD).log; exit 1; }; \
	  cmake --install $(TF_BUILD) >> $(TF_BUILD).log 2>&1 || { tail -20 $(TF_BUILD).log; exit 1; }; \
	fi
	$(PY) -c "from tf2_msgs.msg import TFMessage"
	touch $@

# The live view's test client (tests/ros/js: @foxglove/ws-protocol, pinned by its lock file),
# when npm is on this machine; without it the test says why it is skipped.
$(JS_STAMP): $(JS_DIR)/package.json $(JS_DIR)/package-lock.json | $(PY)
	if command -v npm >/dev/null; then npm ci --prefix $(JS_DIR) --no-audit --no-fund --loglevel=error; fi
	touch $@

# The project itself, non-editable (an editable install skips the data files
# that `ros2 run` needs: ament index marker, package.xml, lib/rollnoise_ros/*).
# build/lib is removed first: setuptools reuses it, so a module deleted from the source tree
# would otherwise still be installed. The kernels are compiled once here, into numba's cache,
# so that every later process loads the same machine code and all of them agree bit for bit
# (rollnoise_core/warmup.py); -P: the installed package, not this checkout's copy.
$(PKG_STAMP): $(SOURCES) $(DEPS_STAMP) | $(PY)
	rm -rf build/lib build/bdist.*
	$(PY) -m pip install -q --no-deps --force-reinstall .
	touch $@

$(STAMP): $(PKG_STAMP) $(IFACE_STAMP) $(TF_STAMP) $(JS_STAMP)
	$(PY) -P -m rollnoise_core.warmup
	touch $@

clean:
	rm -rf $(VENV) build
