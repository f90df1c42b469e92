# Two commands set up a fresh machine: `make demo` (the main job) and `make test`.
# Each creates .venv with the ROS 2 Jazzy wheels, builds msgs_spec/ as tstbi_msgs, installs the
# project; stamps make a second run with nothing changed take seconds.

PYTHON ?= python3.11
VENV   := .venv
BIN    := $(VENV)/bin
STAMPS := $(VENV)/.stamps
MSGS_SRC := $(wildcard msgs_spec/msg/*.msg msgs_spec/srv/*.srv) \
            msgs_spec/CMakeLists.txt msgs_spec/package.xml msgs_spec/pyproject.toml

# Never let Fast DDS multicast out of the machine; one domain for the demo.
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST
export ROS_DOMAIN_ID ?= 17

.PHONY: setup demo test test-fast lint bench clean

setup: $(STAMPS)/project

$(STAMPS)/venv:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	@mkdir -p $(STAMPS) && touch $@

$(STAMPS)/ros: $(STAMPS)/venv requirements-ros.txt
	$(BIN)/python -m pip install -q -r requirements-ros.txt
	@touch $@

$(STAMPS)/msgs: $(STAMPS)/ros $(MSGS_SRC)
	$(BIN)/python -m pip install -q --no-build-isolation --force-reinstall --no-deps ./msgs_spec
	@touch $@

$(STAMPS)/project: $(STAMPS)/msgs pyproject.toml
	$(BIN)/python -m pip install -q -e '.[test]'
	@touch $@

demo: setup
	$(BIN)/tstbi demo

# The quality gates: lint (ruff, the rule set in pyproject.toml), formatting, types (mypy on
# the ROS-free core packages named in pyproject.toml), the layers (import-linter's contract in
# pyproject.toml: no import runs back up), the manual (mkdocs, strict: a broken page or nav
# entry fails).
lint: setup
	$(BIN)/ruff check tstbi_ros tests examples
	$(BIN)/ruff format --check tstbi_ros tests examples
	$(BIN)/mypy
	$(BIN)/lint-imports
	$(BIN)/mkdocs build --strict --quiet

# CI: the gates, then every test. Daily work: `make test-fast` (no end-to-end runs).
# In parallel (pytest-xdist), each worker on a ROS domain of its own (tests/conftest.py);
# more workers than cores, since the end-to-end cases mostly wait on real time.
TEST_WORKERS ?= 3
PYTEST := $(BIN)/python -m pytest -q -n $(TEST_WORKERS) --dist worksteal --durations=15

test: lint
	$(PYTEST)

test-fast: setup
	$(PYTEST) -m "not slow"

bench: setup
	$(BIN)/tstbi bench --transport

clean:
	rm -rf $(VENV) msgs_spec/build build
