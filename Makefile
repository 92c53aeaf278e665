# Set-up and entry points. `make run` and `make test` work on a fresh Debian machine
# with Python 3.11 and pip: they install what is missing first.
PY ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: setup run test lint bench clean

$(STAMP): pyproject.toml scripts/setup-system.sh
	bash scripts/setup-system.sh
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --upgrade pip
	$(BIN)/pip install -e '.[dev,ray]'
	touch $(STAMP)

setup: $(STAMP)

run: $(STAMP)
	$(BIN)/assistdress run

test: $(STAMP)
	$(BIN)/assistdress regress fast
	$(BIN)/python -m pytest

lint: $(STAMP)
	$(BIN)/ruff check . && $(BIN)/ruff format --check .

bench: $(STAMP)
	$(BIN)/python bench/cloth_step.py
	$(BIN)/python bench/control_step.py
	$(BIN)/python bench/report.py baselines/full

clean:
	rm -rf $(VENV) runs build *.egg-info
