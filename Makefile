# Every target does its own set-up (scripts/setup.sh: find Python 3.12, create .venv/, install).
PY := .venv/bin/python
export HF_HUB_OFFLINE := 1
export MUJOCO_GL ?= egl
# `make test` runs the suite in two passes: first every test but the wall-clock ones on PYTEST_WORKERS pytest-xdist
# workers (--dist loadgroup: a file's tests on one worker, its module fixtures built once, but for the files
# tests/conftest.py lets xdist spread), then the wall-clock ones (the fake arm's real-time LeRobot loops, timed stop
# signals, the live panel) in one process with the machine to themselves: a busy second worker starved them.
# PYTEST_WORKERS=0 runs everything in one process, in one pass.
PYTEST_WORKERS ?= 2
DURATIONS := --durations=25
.PHONY: setup demo test test-fast lint bench clean

setup:
	@bash scripts/setup.sh

demo: setup
	$(PY) -m rx200_learn.scripts.rx200_demo --output_dir=outputs/demo

lint: setup
	.venv/bin/ruff check .

test: setup lint
ifeq ($(PYTEST_WORKERS),0)
	$(PY) -m pytest -q $(DURATIONS)
else
	$(PY) -m pytest -q $(DURATIONS) -n $(PYTEST_WORKERS) --dist loadgroup -m "not wall_clock"
	$(PY) -m pytest -q $(DURATIONS) -m wall_clock
endif

test-fast: setup
ifeq ($(PYTEST_WORKERS),0)
	$(PY) -m pytest -q -m "not slow"
else
	$(PY) -m pytest -q -n $(PYTEST_WORKERS) --dist loadgroup -m "not slow and not wall_clock"
	$(PY) -m pytest -q -m "not slow and wall_clock"
endif

bench: setup
	$(PY) benchmarks/kinematics.py --output=outputs/benchmarks/kinematics.json
	$(PY) benchmarks/sim.py --output=outputs/benchmarks/sim.json
	$(PY) benchmarks/perception.py --output=outputs/benchmarks/perception.json
	$(PY) benchmarks/grasp.py --output=outputs/benchmarks/grasp.json
	$(PY) benchmarks/record.py --output=outputs/benchmarks/record.json

clean:
	rm -rf .venv outputs .pytest_cache .hypothesis
