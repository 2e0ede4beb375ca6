# The README's two commands are `make demo` and `make test`; both run the
# idempotent setup first (Debian packages, .venv, pinned deps, catkin build).
SHELL := /bin/bash
TOP := $(abspath .)
VENV := $(TOP)/.venv
PY := $(VENV)/bin/python
# venv first on PATH: rospy-based scripts must not run under a pyenv python3.
RUN := source $(TOP)/env.sh &&

.PHONY: setup test test-python test-ros demo bench lint clean

setup:
	@bash scripts/setup.sh

test: setup
	@bash scripts/run_tests.sh

test-python: setup
	@$(RUN) $(PY) -m pytest -q tests/python

demo: setup
	@$(RUN) bash scripts/demo.sh

lint: setup
	@bash scripts/lint.sh

bench: setup
	@$(RUN) bash scripts/bench_all.sh

clean:
	rm -rf catkin_ws/build catkin_ws/devel .venv
