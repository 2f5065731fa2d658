# vqe: every target is listed by `make help`.
.DEFAULT_GOAL := help
SHELL := /bin/bash
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
BUDGET ?= thesis
RESULTS ?= results
export NUMBA_CACHE_DIR ?= $(CURDIR)/.numba_cache

help: ## list every target with a line each
	@grep -E '^[a-zA-Z0-9_-]+:.*## ' $(MAKEFILE_LIST) | sed -E 's/:.*## /\t/' | awk -F'\t' '{printf "  make %-14s %s\n", $$1, $$2}'

$(STAMP): pyproject.toml requirements.lock
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -c requirements.lock -e '.[dev]'
	touch $(STAMP)

install: $(STAMP) ## create .venv and install the pinned dependencies (requirements.lock)

test: $(STAMP) ## run the whole test suite (what CI runs)
	$(BIN)/python -m pytest -q

test-fast: $(STAMP) ## run the tests not marked slow
	$(BIN)/python -m pytest -q -m "not slow"

lint: $(STAMP) ## ruff lint
	$(BIN)/ruff check vqe pipelines tests

bench: $(STAMP) ## speed benchmarks -> results/bench.json
	$(BIN)/python -m vqe.bench --out $(RESULTS)/bench.json

clean: ## remove caches (numba, pytest); keeps results
	rm -rf .numba_cache .pytest_cache
	find . -name __pycache__ -prune -exec rm -rf {} +

.PHONY: help install test test-fast lint bench clean
