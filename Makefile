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

bench: $(STAMP) ## speed benchmarks -> results/bench.json
	$(BIN)/python -m benchmarks --out $(RESULTS)/bench.json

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

demo: $(STAMP) ## every experiment at the quick budget (minutes), every figure, the report
	@$(MAKE) --no-print-directory thesis BUDGET=quick FIGURES=0
	$(BIN)/python -m pipelines all --results $(RESULTS) --budget quick
	@echo "records: $(RESULTS)/runs (Parquet, one file per sweep point), $(RESULTS)/snapshots"
	@echo "figures: $(RESULTS)/figures/<chapter>/; report: $(RESULTS)/report.md (.html)"
	@echo "MLflow:  $(RESULTS)/mlflow.db; browse with: make ui"

figures: $(STAMP) ## every figure and the claims report from the records already in RESULTS
	$(BIN)/python -m pipelines all --results $(RESULTS)

ui: $(STAMP) ## MLflow UI over results/mlflow.db (RESULTS=, UI_PORT=5000) on 127.0.0.1 only
	MLFLOW_DISABLE_TELEMETRY=true MLFLOW_SERVER_ENABLE_JOB_EXECUTION=false \
	  $(BIN)/mlflow ui --host 127.0.0.1 --port $(UI_PORT) \
	  --backend-store-uri sqlite:///$(abspath $(RESULTS))/mlflow.db

.PHONY: chapter2 chapter3 chapter4 chapter5 chapter6 chapter7 thesis demo figures ui

clean: ## remove caches (numba, pytest); keeps results
	rm -rf .numba_cache .pytest_cache
	find . -name __pycache__ -prune -exec rm -rf {} +

.PHONY: help install test test-fast lint bench clean
