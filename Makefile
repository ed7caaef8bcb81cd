# Two commands: `make reproduce` runs the main job, `make test` the whole test suite.
# Each creates .venv from pyproject.toml when it is missing or older than pyproject.toml.
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
BIN := $(VENV)/bin

.PHONY: reproduce test bench clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(VENV)/.installed: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e .
	touch $@

$(VENV)/.installed-test: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $@ $(VENV)/.installed

reproduce: $(VENV)/.installed
	MPLBACKEND=Agg $(BIN)/jointlab reproduce

test: $(VENV)/.installed-test
	MPLBACKEND=Agg $(BIN)/python -m pytest

clean:
	rm -rf $(VENV) runs .pytest_cache
