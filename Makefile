# The two commands a new user types: `make demo` and `make test`. Each builds what it needs by itself.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-stamp
TEST_STAMP := $(VENV)/.test-installed-stamp
MUTATION_STAMP := $(VENV)/.mutation-installed-stamp

.PHONY: demo test lint pytest firmware-test system-deps bench mutation clean

# The demo needs only the core; the tests also need the linters, the peer filters, MediaPipe, OpenNI's bindings,
# the URDF loader, the network stations' Zenoh and cryptography, the camera channel's aiortc, the live view
# (viser; Playwright drives Debian's chromium, which system-deps installs), and pyarrow for Parquet output.
$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -e .
	touch $@

$(TEST_STAMP): $(STAMP)
	$(BIN)/pip install -q -e '.[dev,peers,mediapipe,openni,dynamixel,ros2,ros2-zenoh,urdf,net,video,view,parquet]'
	touch $@

demo: $(STAMP)
	$(BIN)/telearm demo --speed 4 --report report/

test: system-deps $(TEST_STAMP) lint pytest firmware-test

system-deps:
	@bash scripts/install-system-deps.sh

lint: $(TEST_STAMP)
	$(BIN)/ruff check src tests bench examples
	$(BIN)/mypy

firmware-test:
	@if [ -f firmware/Makefile ]; then $(MAKE) -C firmware test; fi

# tests/firmware need the firmware image: `make -C firmware test` builds it and runs them (sim-test).
pytest: $(TEST_STAMP)
	$(BIN)/pytest -q --ignore=tests/firmware

bench: $(TEST_STAMP)
	$(BIN)/python bench/pipeline.py

$(MUTATION_STAMP): $(TEST_STAMP)
	$(BIN)/pip install -q -e '.[dev,peers,mediapipe,openni,dynamixel,ros2,ros2-zenoh,urdf,net,view,parquet,mutation]'
	touch $@

# Mutation testing of the core modules ([tool.mutmut] in pyproject.toml), then docs/mutation.md from the
# results. Slow (about 7000 mutants; measured 3.3 a second on two busy cores for the 4150 outside filters/,
# 21 minutes), so not in `make test`. Results are kept in mutants/ and reused: a later run tests only what
# changed. MUTANTS='telearm.servo.*' runs only some; JOBS sets the workers.
JOBS ?= 2
mutation: $(MUTATION_STAMP)
	$(BIN)/mutmut run --max-children $(JOBS) $(MUTANTS)
	$(BIN)/python scripts/mutation_report.py

clean:
	rm -rf $(VENV) build report mutants
