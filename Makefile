# gfobench: `make bench` and `make test` are the quick start (see README.md).
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: install test bench lint clean

install: $(STAMP)

$(STAMP): pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -c constraints.txt -e ".[test]"
	touch $(STAMP)

test: install
	$(BIN)/python -m pytest -q -p no:cacheprovider

# mypy maps the package `gfobench` through a link to this checkout (see pyproject.toml)
lint: install
	$(BIN)/ruff check .
	mkdir -p build/typecheck && ln -sfn ../.. build/typecheck/gfobench
	$(BIN)/mypy

# each `make bench` is a new run; RUN=results/runs/NAME resumes or re-reports one
ifndef RUN
RUN := results/runs/bench-$(shell date +%Y%m%d-%H%M%S)
endif

bench: install
	$(BIN)/gfobench run --suite default --out $(RUN)
	$(BIN)/gfobench report $(RUN) -o $(RUN)/report

clean:
	rm -rf $(VENV) build results/runs __pycache__/gfobench-numba-*
