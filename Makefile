# SeaScope: the two commands a user needs.
#   make run   — create .venv, install SeaScope, start `seascope serve` (API :8000, dashboard :8080)
#   make test  — install the test extras into .venv and run the test suite
#   make lint  — ruff (lint) over the code and mypy over app/ (settings in pyproject.toml)
PY ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test lint install clean sample-media

$(BIN)/python:
	$(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip

$(STAMP): $(BIN)/python pyproject.toml
	$(BIN)/python -m pip install -q -e ".[dev]"
	$(BIN)/python -m pip install -q --no-deps mediapipe==0.10.14
	touch $(STAMP)

install: $(STAMP)

run: $(STAMP)
	$(BIN)/seascope serve

test: $(STAMP)
	$(BIN)/python -m pytest -q

lint: $(STAMP)
	$(BIN)/ruff check app tests training synth
	$(BIN)/ruff format --check app tests training synth
	$(BIN)/mypy app

sample-media: $(STAMP)
	$(BIN)/seascope sample-media

clean:
	rm -rf $(VENV) seascope-data test-artifacts
