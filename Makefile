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
# The learners of the full Figure 2 leaderboards (the paper's plus the IRL baselines).
LEARNERS_2B ?= hal,flat,maxent,projection,bc
LEARNERS_2C ?= hal,high,low,flat,maxent,projection,bc

.PHONY: install install-test browser reproduce test test-slow census full bench littledog-media studio-screenshots check-imitation clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

# torch is pinned in the 'baselines' extra to the CPU build (torch==2.13.0); an unpinned
# torch would pull a multi-GB CUDA wheel. constraints.txt holds the numerical stack at the
# versions the leaderboards were made with (MuJoCo 4.2.0, for one, changes every crossing).
$(VENV)/.installed: pyproject.toml constraints.txt | $(BIN)/python
	$(BIN)/python -m pip install --quiet -c constraints.txt -e '.[test,studio,baselines,ray,video,datasets]'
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
	$(BIN)/hal gridworld fig2b --publish --learners $(LEARNERS_2B) --workers $(WORKERS)
	$(BIN)/hal gridworld fig2c --publish --learners $(LEARNERS_2C) --workers $(WORKERS)
	$(BIN)/hal gridworld fig2b --publish --sign-free --learners $(LEARNERS_2B) --workers $(WORKERS)
	$(BIN)/hal gridworld fig2c --publish --sign-free --learners $(LEARNERS_2C) --workers $(WORKERS)
	$(BIN)/hal gridworld fig2b --publish --room-advice trajectory --workers $(WORKERS)
	$(BIN)/hal gridworld fig2c --publish --room-advice trajectory --workers $(WORKERS)
	$(BIN)/hal quadruped table1 --publish --workers $(WORKERS)
	$(BIN)/python benchmarks/bench_gait_boards.py --workers $(WORKERS)

# The README's GIF of the expert's testing-board crossing and its strip (default gait; MuJoCo
# renders offscreen, MUJOCO_GL=egl where there is no display).
littledog-media: install
	$(BIN)/python -m hal_envs.quadruped.littledog --board testing --plan expert --gif leaderboards/littledog-crossing-testing.gif

bench: install
	$(BIN)/python benchmarks/bench_gridworld.py
	$(BIN)/python benchmarks/bench_learners.py --protocol
	$(BIN)/python benchmarks/bench_quadruped.py
	$(BIN)/python benchmarks/bench_littledog.py
	$(BIN)/python benchmarks/bench_imports.py
	$(BIN)/python benchmarks/bench_studio.py
	$(BIN)/python benchmarks/bench_maxent.py --series
	$(BIN)/python benchmarks/make_perf.py

# The README's studio screenshots (leaderboards/studio-*.png), taken in headless Chromium.
studio-screenshots: install
	$(BIN)/python tests/_studio_browser.py --screenshots leaderboards

# imitation 1.0.1 pins gymnasium 0.29 (this project needs >= 1.0), so its MCE-IRL runs in a
# venv of its own, .venv-imitation/, which only the agreement checks use (they exchange .npz
# files of dense arrays with it): tests/test_interop.py and benchmarks/bench_maxent.py.
IMITATION_VENV ?= .venv-imitation
$(IMITATION_VENV)/.installed:
	$(PYTHON) -m venv $(IMITATION_VENV)
	$(IMITATION_VENV)/bin/python -m pip install --quiet torch==2.13.0
	$(IMITATION_VENV)/bin/python -m pip install --quiet imitation==1.0.1
	touch $@

check-imitation: install $(IMITATION_VENV)/.installed
	HAL_IMITATION_PYTHON=$(IMITATION_VENV)/bin/python $(BIN)/python -m pytest -p no:xdist -q -rs tests/test_interop.py
	HAL_IMITATION_PYTHON=$(IMITATION_VENV)/bin/python $(BIN)/python benchmarks/compare_imitation.py

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache .hypothesis
