# Every target does its own set-up (scripts/setup.sh: find Python 3.12, create .venv/, install).
PY := .venv/bin/python
export HF_HUB_OFFLINE := 1
export MUJOCO_GL ?= egl
# The suite runs on pytest-xdist workers (CI has 2 cores); a test file stays on one worker, so the module fixtures
# (a panel, a Ray head, a trained policy) are built once. `make test PYTEST_WORKERS=0` runs it in one process.
PYTEST_WORKERS ?= 2
XDIST := -n $(PYTEST_WORKERS) --dist loadfile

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
