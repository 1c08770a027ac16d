# Two commands do all set-up on a fresh machine with only python3:
#   make demo   create .venv, install hydrosize, run the whole pipeline on a shipped case
#   make check  the whole test suite (what CI runs; make test: all but the long end-to-end runs)
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
DEMO_SPEC ?= configs/demo.yaml

.PHONY: install demo test check bench bench-optimize pipeline thesis-rig calibrate-demo clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(BIN)/hydrosize pipeline $(DEMO_SPEC) --plot
	$(BIN)/hydrosize report $(DEMO_SPEC)

# Two processes, each test file whole in one (module fixtures run once): about half the wall time.
# make test: every test but the few long end-to-end runs (marked long), while working;
# make check: all of them, what CI runs (.ci/run).
test: $(STAMP)
	$(BIN)/python -m pytest -q -n 2 --dist loadfile -m "not long"

check: $(STAMP)
	$(BIN)/python -m pytest -q -n 2 --dist loadfile

# make pipeline CASE=configs/cbv_high_load.yaml: the whole chain, rerun incrementally.
CASE ?= configs/cbv_high_load.yaml
pipeline: $(STAMP)
	$(BIN)/hydrosize pipeline $(CASE) --plot
	$(BIN)/hydrosize report $(CASE)

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_simulate.py

bench-optimize: $(STAMP)
	$(BIN)/python benchmarks/bench_optimize.py

# The stated search that calibrated the default parameter set, then the thesis's findings on it (~2 min).
# The shipped calibration examples: records of two synthetic rigs, then a fit of each (~1 min).
calibrate-demo: $(STAMP)
	$(BIN)/python -m hydrosize.calibrate.demo runs/calibrate_demo
	$(BIN)/hydrosize calibrate configs/calibrate_rig1.yaml --plot
	$(BIN)/hydrosize calibrate configs/calibrate_rig2.yaml --plot

thesis-rig: $(STAMP)
	$(BIN)/python -m hydrosize.thesis_rig configs/thesis_rig/search.yaml

clean:
	rm -rf $(VENV) runs .pytest_cache
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
