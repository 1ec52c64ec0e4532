# swarmfw: `make run` runs the main scenario, `make test` runs lint, types and the test suite.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
OUT    ?= out/run-c9
# pytest-xdist workers for the tests that start no process (JOBS=0: all in pytest's own process); the system tests,
# which start real-time processes, always run one at a time
JOBS   ?= 2

export RERUN_ANALYTICS := 0

.PHONY: install run test test-fast test-deep lint typecheck pytest bench clean

NATIVE := build/native/manifest.json
FIRMWARE_SOURCES := $(wildcard agent/*.py base/*.py protocol/*.py worldsim/*.py)

install: $(STAMP) $(NATIVE)

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	@touch $(STAMP)

# the firmware, the world's hot modules, the envelope codec and the input records compiled with mypyc (base/native.py runs them only while they match these
# sources); when the build fails everything runs pure Python, so install goes on
$(NATIVE): $(STAMP) $(FIRMWARE_SOURCES)
	-$(BIN)/python -m deploy.tools.build_native

run: install
	$(BIN)/swarmfw run --scenario deploy/config/scenarios/c9.toml --transport zenoh --out $(OUT)

lint: install
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

typecheck: install
	$(BIN)/mypy

pytest: install
	$(BIN)/pytest -m "not system" -n $(JOBS)
	$(BIN)/pytest -m system

test: lint typecheck pytest

# the edit loop: lint, types and every test that starts no process and runs no long scenario
test-fast: lint typecheck
	$(BIN)/pytest -m "not slow and not system" -n $(JOBS)

# the property tests with fresh random examples, ten times as many (tests/helpers/examples.py), and the slow runs;
# not the system tests (no property test starts a process)
test-deep: lint typecheck
	$(BIN)/pytest -m "not system" -n $(JOBS) --hypothesis-profile=deep

bench: install
	$(BIN)/swarmfw bench --out out/bench

clean:
	rm -rf out build .mypy_cache .ruff_cache .pytest_cache .hypothesis
