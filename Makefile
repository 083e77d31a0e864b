# Two commands set everything up on a fresh machine:
#   make run    run the paper's scenario (Section IV) and write its results to out/paper
#   make test   run the whole test suite
# Both create the virtual environment .venv on first use, as does
#   make docs   build the documentation site into docs/_build/html (warnings are errors)

PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
DOCS_STAMP := $(VENV)/.docs-installed

.PHONY: run test lint bench docs clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev,mujoco,rl,cluster]'
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/hopperpin simulate --scenario paper --out out/paper

test: $(STAMP)
	$(BIN)/ruff check hopperpin tests benchmarks
	$(BIN)/python -m pytest

lint: $(STAMP)
	$(BIN)/ruff check hopperpin tests benchmarks
	$(BIN)/ruff format --check hopperpin tests benchmarks

bench: $(STAMP)
	$(BIN)/python -m benchmarks

# The documentation's tools (the extra ``docs`` of pyproject.toml), without building the
# package again.
$(DOCS_STAMP): pyproject.toml $(STAMP)
	$(BIN)/python -c "import tomllib; print('\\n'.join(tomllib.load(open('pyproject.toml', 'rb'))['project']['optional-dependencies']['docs']))" > $(VENV)/docs-requirements.txt
	$(BIN)/python -m pip install --quiet -r $(VENV)/docs-requirements.txt
	touch $(DOCS_STAMP)

# The API reference comes from the docstrings; -n -W: a broken docstring, cross-reference
# or link fails the build.
docs: $(DOCS_STAMP)
	rm -rf docs/_build
	$(BIN)/sphinx-build -n -W --keep-going -q -b html docs docs/_build/html

clean:
	rm -rf $(VENV) out .pytest_cache .ruff_cache
