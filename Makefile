# The two commands of the README: `make report` (set up, then the main job) and `make test`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.qtoolkit-installed

.PHONY: report test test-slow venv clean

# (Re)install when pyproject.toml changes; an editable install, so code edits need no reinstall.
$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

venv: $(STAMP)

report: $(STAMP)
	$(BIN)/qtoolkit report

# Two processes (pytest-xdist, one per core; a file's tests stay in one process, so its module
# fixtures are built once). The slow suite (long end-to-end checks and exhaustive sweeps, marked
# `slow`) is left to `make test-slow`, which CI runs after this.
test: $(STAMP)
	$(BIN)/python -m pytest -m "not slow" -n auto --dist loadfile

test-slow: $(STAMP)
	$(BIN)/python -m pytest -m slow -n auto --dist loadfile

clean:
	rm -rf $(VENV) reports/out .pytest_cache
