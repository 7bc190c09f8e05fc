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

# One worker per core (pytest-xdist), each test file on one worker, so that a file's shared
# fixtures are built once; `pytest` alone runs the same suite in one process.
test: $(STAMP)
	$(BIN)/python -m pytest -n auto --dist loadfile

clean:
	rm -rf $(VENV) reports/out .pytest_cache
