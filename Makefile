# One command sets up and runs the tests, one sets up and runs the fleet demo.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: install test test-fast demo fmt lint type check clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	# torch first, pinned: the CPU wheel; unpinned it would pull a multi-GB CUDA build.
	$(BIN)/pip install --quiet torch==2.13.0
	$(BIN)/pip install --quiet -e '.[dev]'
	# MAVProxy for the ground-station interop test; --no-deps keeps out its 1.3 GB of GUI deps.
	$(BIN)/pip install --quiet --no-deps MAVProxy pyserial
	touch $(STAMP)

install: $(STAMP)

lint: $(STAMP)
	$(BIN)/ruff format --check .
	$(BIN)/ruff check .

fmt: $(STAMP)
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

type: $(STAMP)
	$(BIN)/mypy uavfleet/core

# Everything that can run here, slow tests included (what CI runs); sitl tests skip without SITL.
test: $(STAMP) lint
	$(BIN)/python -m pytest -q

# The quick loop for a developer: the same suite without the tests marked slow.
test-fast: $(STAMP) lint
	$(BIN)/python -m pytest -q -m "not slow"

demo: $(STAMP)
	$(BIN)/uavfleet demo

check: lint type test

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache .mypy_cache
