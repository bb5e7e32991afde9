# liftnav: `make setup` (fresh machine -> .venv with everything), `make test`, `make demo`.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: setup test test-all demo lint clean

setup: $(STAMP)

# torch first, pinned to the CPU build that the registry serves for this machine; a plain
# `torch` requirement with nothing installed would pull a multi-GB CUDA build.
$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q torch==2.13.0
	$(BIN)/python -m pip install -q -e '.[dev]'
	$(BIN)/python -m services.people_tracker.weights --ensure
	touch $(STAMP)

test: $(STAMP)
	$(BIN)/python -m pytest -m "not slow"

test-all: $(STAMP)
	$(BIN)/python -m pytest

demo: $(STAMP)
	$(BIN)/liftnav demo

lint: $(STAMP)
	$(BIN)/ruff check shared services tests missions
	$(BIN)/ruff format --check shared services tests missions

clean:
	rm -rf $(VENV) .pytest_cache
