# One-command set-up and runs on a fresh machine (Debian 12, Python 3.11, no ROS 2).
# `make demo` runs the main job, `make test` the test suite; both install what they need.

PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: setup demo test test-all mutation lint bench clean

setup: $(STAMP)

# torch first, pinned. TORCH_INDEX=https://download.pytorch.org/whl/cpu takes PyTorch's CPU
# build; PyPI's Linux wheel is a CUDA build of several GB.
TORCH_INDEX ?=
$(STAMP): setup.py
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q torch==2.13.0 $(if $(TORCH_INDEX),--index-url $(TORCH_INDEX))
	$(PY) -m pip install -q -e '.[test]'
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/qrl-nav demo --out runs/demo

# Two workers, each file on one (its module fixtures, e.g. the colcon build, built once).
# Every test's nodes have their own Discovery Tag, so concurrent tests never see each other.
test: $(STAMP)
	$(PY) -m pytest -q -n 2 --dist loadfile

# Also line and branch coverage of the in-process code (build/coverage.json; CONTRIBUTING.md's
# per-package table is `python scripts/coverage_table.py` of it).
test-all: $(STAMP)
	$(PY) -m pytest -q -m '' --cov=qrl_nav --cov=sim_node --cov-branch \
		--cov-report=term:skip-covered --cov-report=json:build/coverage.json
	$(PY) scripts/coverage_table.py build/coverage.json

# Not part of test: tens of minutes. One module at a time, nice'd; MODULES=features limits it.
mutation: $(STAMP)
	$(PY) -m pip install -q -e '.[mutation]'
	nice -n 10 $(PY) scripts/mutation.py $(MODULES)

lint: $(STAMP)
	$(VENV)/bin/ruff check .

bench: $(STAMP)
	$(VENV)/bin/qrl-nav bench --quick

clean:
	rm -rf $(VENV) runs build install log *.egg-info
