# Single entry point. `make run` and `make test` set up everything they need.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.rollnoise-installed
SOURCES := pyproject.toml $(shell find rollnoise_core rollnoise_ros -name '*.py' -o -name '*.csv' 2>/dev/null)
OUT    ?= results

.PHONY: run test bench setup clean

run: $(STAMP)
	$(VENV)/bin/rollnoise predict --case all --out $(OUT)/fd

test: $(STAMP)
	$(VENV)/bin/pytest -q tests

bench: $(STAMP)
	for b in benchmarks/bench_*.py; do $(PY) $$b || exit 1; done

setup: $(STAMP)

$(PY):
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip

$(STAMP): $(SOURCES) | $(PY)
	$(PY) -m pip install -q '.[test]'
	touch $@

clean:
	rm -rf $(VENV) build
