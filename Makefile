# Two commands do all the set-up on a fresh machine (see README):
#   make reproduce   install into .venv and run the main job (quick profiles, pictures, tables)
#   make test        install with the test extras and run the default test suite
# Everything else: make full (full-protocol leaderboards), make bench (perf.md), make test-slow,
# make studio-screenshots. `hal studio` serves the advice studio (README, "Advice studio").
# (perf-table1.md records the wall time of `make full`'s Table 1 step.)

PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
# Offscreen MuJoCo rendering on machines without a display.
export MUJOCO_GL ?= egl
# Worker processes for sweeps and tests (CI has 2 cores).
WORKERS ?= 2

.PHONY: install install-test browser reproduce test test-slow census full bench studio-screenshots clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

# torch is pinned in the 'baselines' extra to the CPU build (torch==2.13.0); an unpinned
# torch would pull a multi-GB CUDA wheel.
$(VENV)/.installed: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[test,studio,baselines,ray]'
	touch $@

# The studio's browser tests drive Debian's Chromium (Playwright never downloads one here).
# Installed with apt-get when missing and possible; otherwise those tests skip and say why.
CHROMIUM ?= /usr/bin/chromium
browser:
	@if [ -x $(CHROMIUM) ]; then :; \
	elif command -v apt-get >/dev/null 2>&1 && [ "$$(id -u)" = 0 ]; then \
	  echo "installing Debian's chromium for the studio's browser tests"; \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null \
	    || echo "warning: could not install chromium; the browser tests will skip"; \
	else echo "note: no $(CHROMIUM) and no root apt-get; the studio's browser tests will skip"; fi

install: $(VENV)/.installed

reproduce: install
	$(BIN)/hal gridworld demo
	$(BIN)/hal gridworld fig2b --quick --workers $(WORKERS)
	$(BIN)/hal gridworld fig2c --quick --workers $(WORKERS)
	$(BIN)/hal quadruped table1 --quick --workers $(WORKERS)

test: install browser
	$(BIN)/python -m pytest -n $(WORKERS) -q

test-slow: install
	$(BIN)/python -m pytest -n $(WORKERS) -q -m slow

# Every public door tried with the catalogue of bad inputs (tests/doors/catalogue.py): a count
# table of clear errors, documented behaviour, unclear errors, silent acceptance and crashes.
census: install
	$(BIN)/python tests/doors/census.py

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
	$(BIN)/python benchmarks/bench_studio.py
	$(BIN)/python benchmarks/make_perf.py

# The README's studio screenshots (leaderboards/studio-*.png), taken in headless Chromium.
studio-screenshots: install
	$(BIN)/python tests/_studio_browser.py --screenshots leaderboards

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache .hypothesis
