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
# The quick profile from a shared warm start per family (pretrain runs first, inside compare):
# tables of policies that drive, and results/quick/README.md on what they can and cannot show.
demo: setup
	nice -n 10 $(BIN)/rarl-safe compare --profile quick --out results/quick
	@echo "read results/quick/README.md; the comparison that answers the question: docs/results/standard"

lint: setup
	$(BIN)/ruff check rarl_safe solvers scenarios tests benchmarks
	$(BIN)/mypy rarl_safe solvers scenarios benchmarks tests
	$(BIN)/lint-imports

test: lint
	$(BIN)/python -m pytest -q

test-slow: setup
	$(BIN)/python -m pytest -q -m slow

# Results go to $(BENCH_OUT) (default runs/bench, not tracked); the committed figures under
# benchmarks/results/ change only when asked: `make bench BENCH_OUT=benchmarks/results`.
# The last step marks every stated target MET or MISSED (exit status 1 if any is missed).
BENCH_OUT ?= runs/bench
BENCHMARKS := shield_latency risk_update env_step shield_mpc shield_sumo_closed_loop \
	shield_controllers shield_highway_env junction_collisions train_throughput

bench: setup
	mkdir -p $(BENCH_OUT)
	for b in $(BENCHMARKS); do $(BIN)/python benchmarks/$$b.py --out $(BENCH_OUT)/$$b.json || exit 1; done
	$(BIN)/python benchmarks/targets.py $(BENCH_OUT)

clean:
	rm -rf $(VENV) build *.egg-info .mypy_cache .ruff_cache .pytest_cache
