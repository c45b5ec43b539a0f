# dcg's entry points. `make demo` and `make test` set up .venv on first use (pinned versions, see pyproject.toml).
VENV ?= .venv
PY := $(VENV)/bin/python

.PHONY: setup demo test test-slow lint pictures

$(VENV)/.installed: pyproject.toml
	python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[dev]'
	touch $@

setup: $(VENV)/.installed

demo: setup
	$(PY) recipes/demo.py --out results/demo

test: setup
	$(PY) -m pytest -q -m "not slow"

test-slow: setup
	$(PY) -m pytest -q -m slow

lint: setup
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

pictures: setup
	$(PY) -m dcg.plotting --out docs
