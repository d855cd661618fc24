# The workspace's commands. Each target sets up what it needs from nothing:
#   make demo   the main job: the whole stack on the simulated robots (DEMO_ARGS="--help")
#   make test   lint, then every package's tests and the workspace tests in test/, among them
#               the conformance tests with the real `ros2` / `ros2 launch` (make ros2-tools)
#   make build  the virtual environment (.venv, Python 3.11) and `colcon build`
#   make lint   ruff, configured once in pyproject.toml
#   make bench  the benchmarks (src/*/benchmarks/bench_*.py), printing measured ratios
#
# A second run with nothing changed reinstalls nothing: the venv is rebuilt only when
# requirements.txt or constraints.txt change (stamp file .venv/.installed).

SHELL := /bin/bash
.SHELLFLAGS := -eu -o pipefail -c
.DEFAULT_GOAL := help

PYTHON ?= python3.11
VENV := .venv
STAMP := $(VENV)/.installed
ACTIVATE := source $(VENV)/bin/activate
# colcon's setup.bash reads unset variables, so it is sourced with -u off.
SOURCE_WS := $(ACTIVATE) && set +u && source install/setup.bash && set -u

# Keep DDS on this machine (Jazzy's replacement for ROS_LOCALHOST_ONLY). On a robot, override:
#   make demo ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET ROS_DOMAIN_ID=7
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST
export ROS_DOMAIN_ID ?= 0
export MPLBACKEND ?= Agg
export PYTHONUNBUFFERED := 1

# The real ROS 2 command line for the conformance tests: a full ROS 2 install's `ros2` on PATH,
# else the upstream sources in ../shared/ros2-clients installed into the venv (idempotent).
ROS2_CLIENTS ?= ../shared/ros2-clients
ROS2_CLIENTS_INSTALL ?= $(ROS2_CLIENTS)/../tools/ros2-clients-install

.PHONY: help venv build lint test bench demo clean ros2-tools

help:
	@echo "make demo   run the main job on the simulated robot (sets everything up first)"
	@echo "make test   run lint and all tests (sets everything up first)"
	@echo "make build  create .venv and colcon build the workspace"
	@echo "make lint   ruff check + ruff format --check"
	@echo "make ros2-tools  the real ros2 / ros2 launch (PATH, or ../shared/ros2-clients into .venv)"
	@echo "make bench  run the benchmarks"
	@echo "make clean  remove build/, install/, log/ (keeps .venv)"

venv: $(STAMP)

$(STAMP): requirements.txt constraints.txt
	@echo "== setting up $(VENV) with $(PYTHON)"
	@command -v $(PYTHON) >/dev/null || { echo "error: $(PYTHON) not found; install Python 3.11 or run make PYTHON=/path/to/python3.11"; exit 1; }
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/python -m pip install --quiet --disable-pip-version-check -r requirements.txt -c constraints.txt \
	  2>&1 | { grep -v "^WARNING: Location 'file:" || true; }
	touch $@

build: $(STAMP)
	@echo "== colcon build"
	$(ACTIVATE) && colcon --log-base log build --symlink-install --event-handlers console_cohesion- status- summary+

lint: $(STAMP)
	@echo "== ruff"
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

# Outside CI, a clone with neither skips the conformance tests, saying why (pytest -ra lists
# it); with CI=true a missing `ros2` fails them.
ros2-tools: $(STAMP)
	@ros2=$$(command -v ros2 || true); \
	if [ -n "$$ros2" ] && [ "$$ros2" != "$(CURDIR)/$(VENV)/bin/ros2" ]; then \
	  echo "== ros2: $$ros2 (on PATH)"; \
	elif [ -d "$(ROS2_CLIENTS)" ]; then \
	  echo "== ros2: from $(ROS2_CLIENTS) into $(VENV)"; \
	  "$(ROS2_CLIENTS_INSTALL)" $(VENV); \
	elif [ -x $(VENV)/bin/ros2 ]; then \
	  echo "== ros2: $(VENV)/bin/ros2"; \
	else \
	  echo "== ros2: NOT FOUND (not on PATH, no $(ROS2_CLIENTS)): the conformance tests will not run$${CI:+; CI=true, so they fail}"; \
	fi

test: build lint ros2-tools
	@echo "== pytest"
	$(SOURCE_WS) && python -m pytest

bench: build
	$(SOURCE_WS) && python tools/run_benchmarks.py

demo: build
	$(SOURCE_WS) && python -m robot_sim.demo $(DEMO_ARGS)

clean:
	rm -rf build install log
