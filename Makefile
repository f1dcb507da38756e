# Two entry points: `make demo` and `make test`. Both create .venv on first use.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin

.PHONY: demo test test-all build clean

$(BIN)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $@

demo: $(BIN)/.installed
	$(BIN)/cruisefmu table4
	$(BIN)/cruisefmu build
	$(BIN)/cruisefmu paper --out out/paper
	@echo "report: out/paper/report.md (self-contained: out/paper/report.html)"

test: $(BIN)/.installed
	$(BIN)/python -m pytest -q -m "not slow"

test-all: $(BIN)/.installed
	$(BIN)/python -m pytest -q

build: $(BIN)/.installed
	$(BIN)/cruisefmu build

clean:
	rm -rf $(VENV) fmus/*.fmu build *.egg-info
