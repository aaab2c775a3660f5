# Every target does its own set-up (scripts/setup.sh: find Python 3.12, create .venv/, install).
PY := .venv/bin/python
export HF_HUB_OFFLINE := 1
export MUJOCO_GL ?= egl
# One process by default: on a 2-core machine a second pytest-xdist worker starves the real-time tests (the fake
# arm's LeRobot recordings missed their frame counts). `make test PYTEST_WORKERS=2` runs the suite on 2 workers, a
# test file per worker (its module fixtures, e.g. a panel, a Ray head or a trained policy, built once).
PYTEST_WORKERS ?= 0
XDIST := $(if $(filter 0,$(PYTEST_WORKERS)),,-n $(PYTEST_WORKERS) --dist loadfile)

.PHONY: setup demo test test-fast lint bench clean

setup:
	@bash scripts/setup.sh

demo: setup
	$(PY) -m rx200_learn.scripts.rx200_demo --output_dir=outputs/demo

lint: setup
	.venv/bin/ruff check .

test: setup lint
	$(PY) -m pytest -q $(XDIST)

test-fast: setup
	$(PY) -m pytest -q $(XDIST) -m "not slow"

bench: setup
	$(PY) benchmarks/kinematics.py --output=outputs/benchmarks/kinematics.json
	$(PY) benchmarks/sim.py --output=outputs/benchmarks/sim.json
	$(PY) benchmarks/perception.py --output=outputs/benchmarks/perception.json
	$(PY) benchmarks/grasp.py --output=outputs/benchmarks/grasp.json
	$(PY) benchmarks/record.py --output=outputs/benchmarks/record.json

clean:
	rm -rf .venv outputs .pytest_cache .hypothesis
