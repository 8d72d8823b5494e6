# The two commands a new user types: `make demo` and `make test`. Each builds what it needs by itself.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-stamp
TEST_STAMP := $(VENV)/.test-installed-stamp

.PHONY: demo test lint pytest firmware-test system-deps bench clean

# The demo needs only the core; the tests also need the linters, the peer filters, MediaPipe, OpenNI's bindings,
# the URDF loader and the network stations' Zenoh and cryptography.
$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -e .
	touch $@

$(TEST_STAMP): $(STAMP)
	$(BIN)/pip install -q -e '.[dev,peers,mediapipe,openni,dynamixel,ros2,urdf,net]'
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

clean:
	rm -rf $(VENV) build report
