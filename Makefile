# Two commands do everything on a fresh machine: `make demo` (a lab session) and `make test` (all checks).
# Both create .venv and install pushlab into it the first time (and again when pyproject.toml changes).

PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp

.PHONY: demo test lint unit bench-bus clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/pushlab demo

test: lint
	$(PY) -m pytest

lint: $(STAMP)
	$(PY) -m ruff check .
	$(PY) -m ruff format --check .
	$(PY) -m mypy protocols services lab_config

unit: $(STAMP)
	$(PY) -m pytest -m "not integration and not slow"

bench-bus: $(STAMP)
	$(VENV)/bin/pushlab bench bus

clean:
	rm -rf $(VENV) runs .pytest_cache .ruff_cache .mypy_cache
