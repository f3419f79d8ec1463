# heavyhaul: `make demo` and `make test` set everything up from a fresh clone.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-stamp
# pytest-xdist workers for make test (the kernel compiles are single-threaded)
JOBS ?= 2

.PHONY: setup demo test test-slow mutate bench bench-peers bench-startup bench-compile docs clean

$(STAMP): pyproject.toml
	@$(PY) -c 'import sys; sys.exit(sys.version_info < (3, 11))' || \
	  { echo "heavyhaul needs Python >= 3.11; $(PY) is older: run e.g. make PY=python3.11 test"; exit 1; }
	$(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[test,dask,docs]'
	touch $(STAMP)

setup: $(STAMP)

demo: $(STAMP)
	$(BIN)/heavyhaul simulate --preset paper --out demo/paper.nc --plot
	@echo "demo: data in demo/paper.nc, figures in demo/paper_time.png and demo/paper_phase.png"

test: $(STAMP)
	$(BIN)/python -m pytest -q -n $(JOBS) --dist loadfile --durations=20

test-slow: $(STAMP)  # the cases marked slow (pytest's "no tests" exit 5 is fine)
	$(BIN)/python -m pytest -q -m slow; s=$$?; [ $$s -eq 0 ] || [ $$s -eq 5 ]

mutate: $(STAMP)  # one-line mutations of a copy of the source, each against its tests
	$(BIN)/python tools/mutate.py

bench: $(STAMP)  # every table of docs/speed.md: C baselines, lanes, threads, fixed cost, peers
	$(BIN)/python benchmarks/bench.py
	$(BIN)/python benchmarks/startup.py
	$(BIN)/python benchmarks/peers.py --no-sharp-event

bench-peers: $(STAMP)  # with the sharp switch under rk4_event too (12 more CPU-minutes: it chatters)
	$(BIN)/python benchmarks/peers.py

bench-startup: $(STAMP)  # the CLI's fixed cost before the first step, warm cache
	$(BIN)/python benchmarks/startup.py

bench-compile: $(STAMP)  # first-call compile time of the generated kernel as the chain grows
	$(BIN)/python benchmarks/compile_scaling.py

docs: $(STAMP)  # the documentation site in site/; strict: a broken link or reference fails
	$(BIN)/mkdocs build --strict --site-dir site

clean:
	rm -rf demo benchmarks/bin site .pytest_cache
