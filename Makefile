# Two commands do all the set-up on a fresh machine (see README):
#   make reproduce   install into .venv and run the main job (quick profiles, pictures, tables)
#   make test        install with the test extras and run the default test suite
# Everything else: make full (full-protocol leaderboards), make bench (perf.md), make test-slow.
# (perf-table1.md records the wall time of `make full`'s Table 1 step.)

PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
# Offscreen MuJoCo rendering on machines without a display.
export MUJOCO_GL ?= egl
# Worker processes for sweeps and tests (CI has 2 cores).
WORKERS ?= 2

.PHONY: install install-test reproduce test test-slow full bench clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

# torch is pinned in the 'baselines' extra to the CPU build (torch==2.13.0); an unpinned
# torch would pull a multi-GB CUDA wheel.
$(VENV)/.installed: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[test,baselines,ray]'
	touch $@

install: $(VENV)/.installed

reproduce: install
	$(BIN)/hal gridworld demo
	$(BIN)/hal gridworld fig2b --quick --workers $(WORKERS)
	$(BIN)/hal gridworld fig2c --quick --workers $(WORKERS)
	$(BIN)/hal quadruped table1 --quick --workers $(WORKERS)

test: install
	$(BIN)/python -m pytest -n $(WORKERS) -q

test-slow: install
	$(BIN)/python -m pytest -n $(WORKERS) -q -m slow

full: install
	$(BIN)/hal gridworld fig2b --workers $(WORKERS)
	$(BIN)/hal gridworld fig2c --workers $(WORKERS)
	$(BIN)/hal gridworld fig2b --sign-free --workers $(WORKERS)
	$(BIN)/hal gridworld fig2c --sign-free --workers $(WORKERS)
	$(BIN)/hal gridworld fig2b --room-advice trajectory --workers $(WORKERS)
	$(BIN)/hal gridworld fig2c --room-advice trajectory --workers $(WORKERS)
	$(BIN)/hal quadruped table1 --workers $(WORKERS)

bench: install
	$(BIN)/python benchmarks/bench_gridworld.py
	$(BIN)/python benchmarks/bench_learners.py --protocol
	$(BIN)/python benchmarks/bench_quadruped.py
	$(BIN)/python benchmarks/bench_littledog.py
	$(BIN)/python benchmarks/bench_imports.py
	$(BIN)/python benchmarks/make_perf.py

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache .hypothesis
