# Two entry points: `make demo` and `make test`. Both create the venv (VENV, default .venv)
# on first use with PYTHON, which must be CPython 3.11, 3.12 or 3.13:
# `make PYTHON=python3.13 demo` (a name pyenv has but has not selected is found in pyenv's
# versions folder). Without PYTHON an existing venv of one of those versions is
# used as it is, else python3. A venv of another version than PYTHON's is recreated.
# `make clean` removes the venv, the built FMUs and the build files (not out/).
# `make dist` writes the sdist and the wheel to DIST (default dist/) and checks them with
# twine; `make lint`: ruff (lint and format) and mypy on cruisefmu/ and components/.
SUPPORTED := 3.11 3.12 3.13
VENV ?= .venv
BIN := $(VENV)/bin
# "X.Y" of the interpreter given as $(1), empty when it does not run
PRINT_VERSION := -c 'import sys; print("%d.%d" % sys.version_info[:2])'
version_of = $(shell $(1) $(PRINT_VERSION) 2>/dev/null)
ifeq ($(origin PYTHON),undefined)
  PYTHON := $(if $(filter $(SUPPORTED),$(call version_of,$(BIN)/python)),$(BIN)/python,python3)
endif
PYVER := $(call version_of,$(PYTHON))
# A python3.11/3.12/3.13 that does not run (a pyenv shim of a version pyenv has not
# selected): pyenv's own interpreter of that version, when it is installed
ASKED := $(filter $(SUPPORTED),$(patsubst python%,%,$(notdir $(PYTHON))))
ifeq ($(PYVER)-$(if $(ASKED),yes),-yes)
  PYENV_PYTHON := $(lastword $(sort $(wildcard $(or $(PYENV_ROOT),$(HOME)/.pyenv)/versions/$(ASKED).*/bin/python$(ASKED))))
  ifneq ($(PYENV_PYTHON),)
    $(info make: $(PYTHON) does not run here; using $(PYENV_PYTHON))
    override PYTHON := $(PYENV_PYTHON)
    PYVER := $(call version_of,$(PYTHON))
  endif
endif
# true when the interpreter given as $(1) runs and is Python $(PYVER)
IS_PYVER = { [ -n "$(PYVER)" ] && [ "$$($(1) $(PRINT_VERSION) 2>/dev/null)" = "$(PYVER)" ]; }
# the install stamps name the version: another PYTHON's version finds none and reinstalls
STAMP := $(BIN)/.installed-$(PYVER)
# pytest worker processes (pytest-xdist), one test file per worker at a time; 0 = in process
PYTEST_WORKERS ?= 2
PYTEST := $(BIN)/python -m pytest -q -n $(PYTEST_WORKERS) --dist loadfile

.PHONY: demo test test-all test-fmus build clean venv dist lint

# The runtime install (what `make demo` needs). A venv whose python does not run or is not
# PYTHON's version (left by an earlier failure or another PYTHON) is removed first; a venv
# this recipe creates is removed again if creating it or the install fails, so no half-made
# venv stays.
$(STAMP): pyproject.toml
	@if [ -e $(VENV) ] && ! $(call IS_PYVER,$(BIN)/python); then \
	    echo "make: removing $(VENV): its python is missing or not Python $(or $(PYVER),PYTHON's version)"; \
	    rm -rf $(VENV); fi
	@if [ ! -e $(VENV) ]; then \
	    if [ -z "$(filter $(SUPPORTED),$(PYVER))" ]; then \
	        echo "make: PYTHON=$(PYTHON) is not Python 3.11, 3.12 or 3.13" \
	             "($$($(PYTHON) --version 2>&1 | head -n 1 || true)); run e.g. make PYTHON=python3.12 $(MAKECMDGOALS)" >&2; \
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
$(STAMP)-test: $(STAMP)
	@echo "make: installing the test extras into $(VENV)"
	$(BIN)/python -m pip install --progress-bar on -e '.[test]'
	touch $@

venv: $(STAMP)

demo: $(STAMP)
	$(BIN)/cruisefmu table4
	$(BIN)/cruisefmu build
	$(BIN)/cruisefmu build --fmi-version 3
	$(BIN)/cruisefmu paper --out out/paper

test: $(STAMP)-test
	$(PYTEST) -m "not slow"

test-all: $(STAMP)-test
	$(PYTEST)

# The FMUs' own tests (what CI runs on the other Pythons, after `make demo` there).
FMU_TESTS := tests/test_fmus.py tests/test_c_host.py tests/test_native_runtime.py \
             tests/test_same_outputs.py tests/test_stdlib_models.py
test-fmus: $(STAMP)-test
	$(PYTEST) -m "not slow" $(FMU_TESTS)

build: $(STAMP)
	$(BIN)/cruisefmu build
	$(BIN)/cruisefmu build --fmi-version 3

# The release: sdist and wheel by the pinned build backend (pyproject.toml), checked.
DIST ?= dist
dist: $(STAMP)-test
	rm -f $(DIST)/cruisefmu-*.tar.gz $(DIST)/cruisefmu-*.whl
	$(BIN)/python -m build --outdir $(DIST)
	$(BIN)/twine check --strict $(DIST)/cruisefmu-*.tar.gz $(DIST)/cruisefmu-*.whl

# Every check runs, then make fails if one found something. mypy sees components/ under
# its installed name through a link in build/lint; it checks it as Python 3.10, the
# oldest mypy knows (the FMUs run it from 3.9 on: ruff checks its syntax as 3.9).
LINT_PATHS := cruisefmu components
lint: $(STAMP)-test
	@mkdir -p build/lint && ln -sfn ../../components build/lint/cruisefmu_components
	@status=0; \
	$(BIN)/ruff check $(LINT_PATHS) || status=1; \
	$(BIN)/ruff format --check $(LINT_PATHS) || status=1; \
	$(BIN)/mypy || status=1; \
	$(BIN)/mypy --python-version 3.10 -p cruisefmu_components || status=1; \
	exit $$status

clean:
	rm -rf $(VENV) fmus/*.fmu fmus/fmi3 build *.egg-info dist
