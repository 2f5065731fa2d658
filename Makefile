# vqe: every target is listed by `make help`.
.DEFAULT_GOAL := help
SHELL := /bin/bash
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
BUDGET ?= thesis
RESULTS ?= results
# wall seconds per experiment of the last `make thesis` (or demo) run (vqe.records.timings)
TIMINGS ?= $(RESULTS)/timings.json
# FIGURES=0: a chapter target runs its experiments only (the demo draws every figure once)
FIGURES ?= 1
export NUMBA_CACHE_DIR ?= $(CURDIR)/.numba_cache

help: ## list every target with a line each
	@grep -E '^[a-zA-Z0-9_-]+:.*## ' $(MAKEFILE_LIST) | sed -E 's/:.*## /\t/' | awk -F'\t' '{printf "  make %-14s %s\n", $$1, $$2}'

# Every package installed is pinned: runtime ones in requirements.lock, the tools (tests, lint,
# Dask, the build backend, pip itself) in requirements-dev.lock
LOCKS := -c requirements.lock -c requirements-dev.lock

$(STAMP): pyproject.toml requirements.lock requirements-dev.lock
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet $(LOCKS) --upgrade pip
	$(BIN)/pip install --quiet $(LOCKS) --build-constraint requirements-dev.lock -e '.[dev]'
	touch $(STAMP)

install: $(STAMP) ## create .venv, install vqe (editable) and the pinned dependencies (*.lock)

# pytest-xdist workers: the suite is single-threaded Python, subprocesses and waits, so two
# workers on two cores take about half the wall time (TEST_WORKERS=0: one process)
TEST_WORKERS ?= 2

test: $(STAMP) ## run the whole test suite (CI runs make demo, then this)
	$(BIN)/python -m pytest -q -n $(TEST_WORKERS)

test-fast: $(STAMP) ## run the tests not marked slow
	$(BIN)/python -m pytest -q -n $(TEST_WORKERS) -m "not slow"

lint: $(STAMP) ## ruff lint
	$(BIN)/ruff check vqe pipelines tests

bench: $(STAMP) ## speed benchmarks -> results/bench.json (with results/peers.json if made)
	$(BIN)/python -m benchmarks --out $(RESULTS)/bench.json

# The peers (benchmarks/peers/README.md) in their own venv: mushroom-rl 1.10.2 pins numpy 1.24
PEERS_VENV := .venv-peers
PEERS_STAMP := $(PEERS_VENV)/.installed

$(PEERS_STAMP): benchmarks/peers/requirements.txt
	$(PY) -m venv $(PEERS_VENV)
	$(PEERS_VENV)/bin/pip install --quiet -r benchmarks/peers/requirements.txt
	$(PEERS_VENV)/bin/pip install --quiet --no-deps mushroom-rl==1.10.2
	touch $(PEERS_STAMP)

peers: $(PEERS_STAMP) ## MushroomRL and plain gymnasium on MountainCar -> results/peers.json
	$(PEERS_VENV)/bin/python benchmarks/peers/run.py --out $(RESULTS)/peers.json

# The whole suite on the newest versions pyproject.toml's ranges admit -- what `pip install .`
# brings today, where the locks pin what CI runs -- in a venv made afresh each time (the newest
# versions change); their list in .venv-newest/installed.txt (docs/interpretations.md,
# "Packaging")
NEWEST_VENV := .venv-newest

test-newest: ## the whole suite on the newest versions the declared ranges admit (own venv)
	rm -rf $(NEWEST_VENV)
	$(PY) -m venv $(NEWEST_VENV)
	$(NEWEST_VENV)/bin/pip install --quiet --upgrade pip
	$(NEWEST_VENV)/bin/pip install --quiet -e '.[dev]'
	$(NEWEST_VENV)/bin/pip freeze --exclude-editable > $(NEWEST_VENV)/installed.txt
	$(NEWEST_VENV)/bin/python -m pytest -q -n $(TEST_WORKERS)

# ---- experiments (docs/sweeps.md): each chapter runs every conf/experiment/ch<N>_*.yaml ----
UI_PORT ?= 5000
chapter_ids = $(sort $(basename $(notdir $(wildcard conf/experiment/ch$(1)_*.yaml))))
define run_chapter
	@ids="$(call chapter_ids,$(1))"; \
	if [ -z "$$ids" ]; then echo "no experiment configs for chapter $(1) in conf/experiment/"; exit 1; fi; \
	for id in $$ids; do \
	  echo "== $$id (budget=$(BUDGET), results in $(RESULTS))"; \
	  $(BIN)/python -m vqe.records.timings run $(TIMINGS) $$id -- \
	    $(BIN)/python -m vqe -m +experiment=$$id budget=$(BUDGET) results_dir=$(RESULTS) || exit $$?; \
	done
	@if [ "$(FIGURES)" = 1 ]; then \
	  $(BIN)/python -m pipelines ch$(1) --results $(RESULTS) --budget $(BUDGET); fi
endef

chapter2: $(STAMP) ## chapter 2 (Q-Block vs Q-Table) at BUDGET=thesis; BUDGET=quick: reduced
	$(call run_chapter,2)

chapter3: $(STAMP) ## chapter 3 (nearest-site search methods) at BUDGET
	$(call run_chapter,3)

chapter4: $(STAMP) ## chapter 4 (4-D bait world: lattice, VQE with radius) at BUDGET
	$(call run_chapter,4)

chapter5: $(STAMP) ## chapter 5 (noisy and rotated VQE lattices, Models I and II) at BUDGET
	$(call run_chapter,5)

chapter6: $(STAMP) ## chapter 6 (the addition method) at BUDGET
	$(call run_chapter,6)

chapter7: $(STAMP) ## chapter 7 (the integration method) at BUDGET
	$(call run_chapter,7)

thesis: $(STAMP) ## every chapter's experiments at BUDGET (thesis); wall seconds each -> TIMINGS
	@$(BIN)/python -m vqe.records.timings start $(TIMINGS) --budget $(BUDGET)
	@$(MAKE) --no-print-directory chapter2 chapter3 chapter4 chapter5 chapter6 chapter7
	@echo "wall seconds per experiment: $(TIMINGS)"

# Beyond the thesis (vqe.pipelines.beyond): the stores on Gymnasium's classic control, budgets
# full (about 30 minutes on 2 cores) and quick; the beyond_* experiments have no thesis budget
BEYOND_BUDGET ?= full
beyond: $(STAMP) ## the stores on MountainCar, CartPole, Acrobot, Pendulum (BEYOND_BUDGET=full|quick)
	@for id in $(sort $(basename $(notdir $(wildcard conf/experiment/beyond_*.yaml)))); do \
	  echo "== $$id (budget=$(BEYOND_BUDGET), results in $(RESULTS))"; \
	  $(BIN)/python -m vqe -m +experiment=$$id budget=$(BEYOND_BUDGET) results_dir=$(RESULTS) \
	    || exit $$?; \
	done
	@if [ "$(FIGURES)" = 1 ]; then \
	  $(BIN)/python -m pipelines beyond --results $(RESULTS) --budget $(BEYOND_BUDGET); fi

demo: $(STAMP) ## every experiment at the quick budget (minutes), every figure, the report
	@$(MAKE) --no-print-directory thesis BUDGET=quick FIGURES=0
	$(BIN)/python -m pipelines all --results $(RESULTS) --budget quick
	@echo "records: $(RESULTS)/runs (Parquet, one file per sweep point), $(RESULTS)/snapshots"
	@echo "figures: $(RESULTS)/figures/<chapter>/; report: $(RESULTS)/report.md (.html)"
	@echo "MLflow:  $(RESULTS)/mlflow.db; browse with: make ui"

figures: $(STAMP) ## every figure and the claims report from the records already in RESULTS
	$(BIN)/python -m pipelines all --results $(RESULTS)

ui: $(STAMP) ## MLflow UI over RESULTS (results) on 127.0.0.1:UI_PORT (5000); prints each runs table's link
	$(BIN)/python -m vqe.records.ui $(RESULTS) --port $(UI_PORT)

# The multiverse of readings (issue 17, vqe/multiverse.py): every claim's experiment under other
# readings of what the thesis leaves open, then the robustness table and figure. Its own budget:
# reduced (the default here, well under 30 minutes on 2 cores), or BUDGET=thesis. JOBS: workers.
JOBS ?= 2
MV_BUDGET = $(if $(and $(filter-out file,$(origin BUDGET)),$(filter thesis,$(BUDGET))),thesis,reduced)

multiverse: $(STAMP) ## every claim under other readings (reduced budget; BUDGET=thesis) -> RESULTS/multiverse
	$(BIN)/python -m vqe.multiverse run --budget $(MV_BUDGET) --root $(RESULTS)/multiverse --jobs $(JOBS)
	$(BIN)/python -m vqe.pipelines.robustness --root $(RESULTS)/multiverse --budget $(MV_BUDGET)

.PHONY: chapter2 chapter3 chapter4 chapter5 chapter6 chapter7 thesis beyond demo figures ui multiverse

clean: ## remove caches (numba, pytest); keeps results
	rm -rf .numba_cache .pytest_cache
	find . -name __pycache__ -prune -exec rm -rf {} +

.PHONY: help install test test-fast test-newest lint bench peers clean
