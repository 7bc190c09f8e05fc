# The two commands of the README: `make report` (set up, then the main job) and `make test`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.qtoolkit-installed

.PHONY: report test venv clean

# (Re)install when pyproject.toml changes; an editable install, so code edits need no reinstall.
$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

venv: $(STAMP)

report: $(STAMP)
	$(BIN)/qtoolkit report

# One process: under pytest-xdist (tried, issue 14) two workers compiling the same batch kernel
# on a cold cache raced on its files (README, Caches).
test: $(STAMP)
	$(BIN)/python -m pytest

clean:
	rm -rf $(VENV) reports/out .pytest_cache
