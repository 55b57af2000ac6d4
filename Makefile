# One command sets up and runs the tests, one sets up and runs the fleet demo.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# requirements/*.lock pin every direct and transitive dependency; fly ⊂ train ⊂ dev.
LOCKS := requirements/fly.lock requirements/train.lock requirements/dev.lock
PIP_COMPILE := $(BIN)/pip-compile --quiet --strip-extras --no-emit-index-url --no-emit-find-links \
	--unsafe-package uavfleet $(if $(UPGRADE),--upgrade)

.PHONY: install lock test test-fast demo fmt lint type check clean

$(STAMP): pyproject.toml $(LOCKS) requirements/mavproxy.lock
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	# torch first, pinned: the CPU wheel; unpinned it would pull a multi-GB CUDA build.
	$(BIN)/pip install --quiet torch==2.13.0
	# Exactly the lock (pip included), then the package itself without resolving anything.
	$(BIN)/pip install --quiet -r requirements/dev.lock
	$(BIN)/pip install --quiet --no-deps -e .
	# MAVProxy for the ground-station interop test; --no-deps keeps out its 1.3 GB of GUI deps.
	$(BIN)/pip install --quiet --no-deps -r requirements/mavproxy.lock
	# The real-browser test drives Debian's chromium (Playwright's own browsers are never fetched).
	command -v chromium >/dev/null || { apt-get update -qq && apt-get install -y -qq chromium; }
	touch $(STAMP)

install: $(STAMP)

# Re-resolve the locks from pyproject.toml, keeping the pins that still fit (UPGRADE=1: the newest
# of everything). Each lock is constrained by the smaller one, so the three agree. Review the diff
# and commit it; the next make installs it.
lock: $(STAMP)
	$(PIP_COMPILE) --extra fly -o requirements/fly.lock pyproject.toml
	$(PIP_COMPILE) --extra train -c requirements/fly.lock -o requirements/train.lock pyproject.toml
	$(PIP_COMPILE) --extra dev -c requirements/train.lock -o requirements/dev.lock pyproject.toml

lint: $(STAMP)
	$(BIN)/ruff format --check .
	$(BIN)/ruff check .

fmt: $(STAMP)
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

# Every strict package that pyproject.toml names ([tool.mypy] packages).
type: $(STAMP)
	$(BIN)/mypy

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
