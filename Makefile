# Two commands for a fresh clone: `make demo` and `make test`. Both set up .venv first and are
# quick when it is already up to date (the stamp files track pyproject.toml).
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
export MPLBACKEND := Agg

.PHONY: demo test lint bench clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(VENV)/.installed: $(BIN)/python pyproject.toml
	$(BIN)/python -m pip install --quiet -e .
	touch $@

# The tests include interop against real ROS 2 (rclpy on Fast DDS): the dds extra comes with them.
$(VENV)/.installed-test: $(VENV)/.installed pyproject.toml
	$(BIN)/python -m pip install --quiet -e '.[test,dds]'
	touch $@

demo: $(VENV)/.installed
	$(BIN)/clusterspace compile
	$(BIN)/clusterspace run escort --out runs/escort --force
	$(BIN)/clusterspace run patrol --out runs/patrol --force
	@echo "Results (metrics.json, trajectory.csv, run.log, run.mcap for Foxglove, paths.png, errors.png) are in runs/escort/ and runs/patrol/"

lint: $(VENV)/.installed-test
	$(BIN)/ruff check src tests benchmarks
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

clean:
	rm -rf $(VENV) build src/*.egg-info .pytest_cache .mypy_cache .ruff_cache
