# Two commands do all the set-up on a fresh machine (Python >= 3.10 with venv):
#   make eval   installs navsim-lite (no torch: the shipped agents run on ONNX Runtime) into .venv and runs the main job
#   make test   installs navsim-lite with the test tools into .venv, then lints and runs the test suite
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
AGENT ?= diffe2e
PYTEST_ARGS ?=

.PHONY: eval test install install-dev lint

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --progress-bar on --upgrade pip

install: $(BIN)/python
	$(BIN)/pip install --progress-bar on -e .

# torch with its CUDA wheels (~4 GB downloaded, ~6.5 GB installed) goes in first and alone: pip holds every
# download of one install until it ends, so one install of everything peaks ~3 GB higher on disk
# (the requirement as pyproject.toml's learning extra spells it)
TORCH_REQUIREMENT = $(shell sed -n 's/^learning = \["\(torch[^"]*\)".*/\1/p' pyproject.toml)

install-dev: $(BIN)/python
	$(if $(TORCH_REQUIREMENT),,$(error pyproject.toml's learning extra no longer starts with torch: update TORCH_REQUIREMENT))
	$(BIN)/pip install --progress-bar on "$(TORCH_REQUIREMENT)"
	$(BIN)/pip install --progress-bar on -e ".[learning,ray,dev]"

eval: install
	$(BIN)/navsim-lite eval --agent $(AGENT)

lint: install-dev
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

test: lint
	$(BIN)/python -m pytest -q $(PYTEST_ARGS)
