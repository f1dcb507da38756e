# Two entry points: `make demo` and `make test`. Both create .venv on first use, with
# PYTHON (default python3), which must be Python 3.11: `make PYTHON=python3.11 demo`.
# `make clean` removes .venv, the built FMUs and the build files (not out/).
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
# true when the interpreter given as $(1) runs and is Python 3.11
IS_PY311 = $(1) -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' >/dev/null 2>&1

.PHONY: demo test test-all build clean venv

# The runtime install (what `make demo` needs). A .venv whose python does not run or is not
# 3.11 (left by an earlier failure or another PYTHON) is removed first; a .venv this recipe
# creates is removed again if creating it or the install fails, so no half-made .venv stays.
$(BIN)/.installed: pyproject.toml
	@if [ -e $(VENV) ] && ! $(call IS_PY311,$(BIN)/python); then \
	    echo "make: removing $(VENV): its python is missing or not Python 3.11"; rm -rf $(VENV); fi
	@if [ ! -e $(VENV) ]; then \
	    if ! $(call IS_PY311,$(PYTHON)); then \
	        echo "make: PYTHON=$(PYTHON) is not a Python 3.11 interpreter" \
	             "($$($(PYTHON) --version 2>&1 | head -n 1 || true)); run e.g. make PYTHON=python3.11 $(MAKECMDGOALS)" >&2; \
	        exit 1; fi; \
	    echo "make: creating $(VENV) with $$($(PYTHON) --version 2>&1)"; \
	    $(PYTHON) -m venv $(VENV) || { rm -rf $(VENV); exit 1; }; \
	    touch $(VENV)/.new; fi
	@echo "make: installing cruisefmu and its pinned dependencies into $(VENV)"
	@$(BIN)/python -m pip install --progress-bar on -e . || { \
	    if [ -e $(VENV)/.new ]; then rm -rf $(VENV); echo "make: install failed; removed the new $(VENV)" >&2; fi; \
	    exit 1; }
	@rm -f $(VENV)/.new
	@# bytecode written once: a command then starts without compiling the project's modules
	@# (with PYTHONDONTWRITEBYTECODE set, every start would compile them; docs/benchmarks.md)
	@$(BIN)/python -m compileall -q cruisefmu components >/dev/null
	touch $@

# The test extras on top (`make test` only).
$(BIN)/.installed-test: $(BIN)/.installed
	@echo "make: installing the test extras into $(VENV)"
	$(BIN)/python -m pip install --progress-bar on -e '.[test]'
	touch $@

venv: $(BIN)/.installed

demo: $(BIN)/.installed
	$(BIN)/cruisefmu table4
	$(BIN)/cruisefmu build
	$(BIN)/cruisefmu paper --out out/paper
	@echo "report: out/paper/report.md (self-contained: out/paper/report.html)"

test: $(BIN)/.installed-test
	$(BIN)/python -m pytest -q -m "not slow"

test-all: $(BIN)/.installed-test
	$(BIN)/python -m pytest -q

build: $(BIN)/.installed
	$(BIN)/cruisefmu build

clean:
	rm -rf $(VENV) fmus/*.fmu build *.egg-info
