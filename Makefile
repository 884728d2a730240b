# Two entry points: `make demo` (set up + main job) and `make test` (set up + tests).
# Both create .venv when it is missing.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
# This environment ships a CPU build of torch 2.13.0 on local disk; a looser pin
# would download a multi-GB CUDA build. The package itself only asks for a range.
TORCH_SPEC ?= torch==2.13.0

.PHONY: setup demo test test-slow lint bench clean

setup: $(VENV)/.installed

$(VENV)/.installed: pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet "$(TORCH_SPEC)"
	$(BIN)/python -m pip install --quiet -e ".[dev]"
	touch $@

# The main job: every method x shield on/off x 3 scenario families, 2 seeds (about 15-20
# minutes on 2 idle cores); tables and plots under results/quick (docs/results/ holds a run).
demo: setup
	$(BIN)/rarl-safe compare --profile quick --out results/quick

lint: setup
	$(BIN)/ruff check rarl_safe solvers scenarios tests benchmarks
	$(BIN)/mypy rarl_safe solvers scenarios benchmarks tests
	$(BIN)/lint-imports

test: lint
	$(BIN)/python -m pytest -q

test-slow: setup
	$(BIN)/python -m pytest -q -m slow

bench: setup
	$(BIN)/python benchmarks/shield_latency.py
	$(BIN)/python benchmarks/risk_update.py
	$(BIN)/python benchmarks/env_step.py
	$(BIN)/python benchmarks/shield_mpc.py
	$(BIN)/python benchmarks/shield_sumo_closed_loop.py
	$(BIN)/python benchmarks/shield_controllers.py
	$(BIN)/python benchmarks/shield_highway_env.py
	$(BIN)/python benchmarks/junction_collisions.py
	$(BIN)/python benchmarks/train_throughput.py

clean:
	rm -rf $(VENV) build *.egg-info .mypy_cache .ruff_cache .pytest_cache
