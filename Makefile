# Two commands for a fresh clone: `make demo` and `make test`. Both set up .venv first and are
# quick when it is already up to date (the stamp files track pyproject.toml and the lock).
#
# The environment is locked: constraints.txt holds every distribution at an exact version (pip,
# setuptools and wheel too), so a new release on the package index cannot change what `make test` runs.
# `make lock` refreshes it: the newest releases within pyproject.toml's ranges, in a scratch
# environment, through ruff, mypy and the whole suite; only then is constraints.txt rewritten.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
LOCK := constraints.txt
# The build backend comes from the lock too: the project is built in .venv, not in pip's isolated
# environment (which would take the newest setuptools).
PIP := $(BIN)/python -m pip install --quiet --constraint $(LOCK) --no-build-isolation
export MPLBACKEND := Agg

.PHONY: demo test lint bench lock clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

$(VENV)/.installed: $(BIN)/python pyproject.toml $(LOCK)
	$(BIN)/python -m pip install --quiet --constraint $(LOCK) pip setuptools wheel
	$(PIP) -e .
	touch $@

# The tests include interop against real ROS 2 (rclpy on Fast DDS): the dds extra comes with them.
$(VENV)/.installed-test: $(VENV)/.installed pyproject.toml $(LOCK)
	$(PIP) -e '.[test,dds]'
	touch $@

demo: $(VENV)/.installed
	$(BIN)/clusterspace compile
	$(BIN)/clusterspace run escort
	$(BIN)/clusterspace run patrol
	@echo "Results (metrics.json, trajectory.csv, run.log, run.mcap for Foxglove, paths.png, errors.png) are in runs/escort/latest/ and runs/patrol/latest/ (a new folder for every run, as 'clusterspace run' makes)"
	@echo "The clusterspace command is in .venv/bin: 'source .venv/bin/activate' puts it on your PATH"

lint: $(VENV)/.installed-test
	$(BIN)/ruff check src tests benchmarks tools
	$(BIN)/mypy

test: $(VENV)/.installed-test lint
	$(BIN)/python -m pytest

bench: $(VENV)/.installed-test
	$(BIN)/python benchmarks/bench_kinematics.py
	$(BIN)/python benchmarks/bench_step.py
	$(BIN)/python benchmarks/bench_sim.py
	$(BIN)/python benchmarks/bench_controller.py
	$(BIN)/python benchmarks/bench_ros2_codec.py
	$(BIN)/python benchmarks/bench_ros2_startup.py
	$(BIN)/python benchmarks/bench_ros2_latency.py
	$(BIN)/python benchmarks/bench_pilot.py
	$(BIN)/python benchmarks/bench_safety.py

# The newest releases within pyproject.toml's ranges, tested: a scratch environment (.venv-lock) installs
# them without the lock and runs what `make test` runs; constraints.txt is rewritten only if all passes.
lock:
	rm -rf $(VENV)-lock
	$(PYTHON) -m venv $(VENV)-lock
	$(VENV)-lock/bin/python -m pip install --quiet --upgrade pip setuptools wheel
	$(VENV)-lock/bin/python -m pip install --quiet -e '.[test,dds]'
	$(VENV)-lock/bin/ruff check src tests benchmarks tools
	$(VENV)-lock/bin/mypy
	$(VENV)-lock/bin/python -m pytest
	$(VENV)-lock/bin/python tools/lock.py > $(LOCK).new
	mv $(LOCK).new $(LOCK)
	rm -rf $(VENV)-lock
	@echo "$(LOCK) rewritten: review 'git diff $(LOCK)', run 'make test', commit it"

clean:
	rm -rf $(VENV) $(VENV)-lock build src/*.egg-info .pytest_cache .mypy_cache .ruff_cache
