# heavyhaul: `make demo` and `make test` set everything up from a fresh clone.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-stamp
# pytest-xdist workers for make test (the kernel compiles are single-threaded)
JOBS ?= 2
# byte code of the sources, as a regular (not editable) install writes it: without it each
# command compiles heavyhaul's modules again where PYTHONDONTWRITEBYTECODE is set
# (`python benchmarks/startup.py bytecode`; docs/speed.md, "Peers and the fixed cost")
PYC = $(BIN)/python -m compileall -q src

.PHONY: setup demo reproduce browser test test-slow mutate bench bench-peers bench-startup bench-compile docs clean

$(STAMP): pyproject.toml
	@$(PY) -c 'import sys; sys.exit(sys.version_info < (3, 11))' || \
	  { echo "heavyhaul needs Python >= 3.11; $(PY) is older: run e.g. make PY=python3.11 test"; exit 1; }
	$(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[test,dask,docs]'
	$(PYC)
	$(BIN)/heavyhaul compile  # the kernels into Numba's cache now, not on the first run
	touch $(STAMP)

setup: $(STAMP)

demo: $(STAMP)  # the paper preset's run, then the quick report (2-5 minutes on 2 cores)
	$(BIN)/heavyhaul simulate --preset paper --out demo/paper.nc --plot
	$(BIN)/heavyhaul reproduce --out demo/report
	@echo "demo: data in demo/paper.nc, figures in demo/paper_time.png and demo/paper_phase.png;"
	@echo "demo: the quick report in demo/report/index.html (Markdown twin demo/report/index.md,"
	@echo "      figures in demo/report/img, runs in demo/report/runs); make reproduce writes the full one"

reproduce: $(STAMP)  # the full report in report/ (10-45 minutes on 2 cores; it says so first)
	$(BIN)/heavyhaul reproduce --full --out report

# Debian's chromium and chromedriver for the report's browser test: installed where this
# runs as root with apt-get (as on CI); elsewhere the test is skipped (it fails on CI).
browser:
	@if command -v chromium >/dev/null && command -v chromedriver >/dev/null; then :; \
	elif [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	  echo "browser: installing chromium and chromium-driver (apt-get)"; \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium chromium-driver >/dev/null; \
	else echo "browser: no chromium/chromedriver and not root: the browser test will be skipped"; fi

test: $(STAMP) browser
	$(BIN)/python -m pytest -q -n $(JOBS) --dist loadfile --no-loadscope-reorder --durations=20

test-slow: $(STAMP)  # the cases marked slow (pytest's "no tests" exit 5 is fine)
	$(BIN)/python -m pytest -q -m slow; s=$$?; [ $$s -eq 0 ] || [ $$s -eq 5 ]

mutate: $(STAMP)  # one-line mutations of a copy of the source, each against its tests
	$(BIN)/python tools/mutate.py

# The JAX peer (jax and diffrax, the versions benchmarks/results/peers.md ran) in a venv
# of its own, kept apart from heavyhaul's; where they cannot be installed, the peers
# script skips its JAX rows and says why, and later runs do not try again until the
# venv is removed.
JAXVENV := .venv-jax
JAXPKGS := jax==0.10.2 jaxlib==0.10.2 diffrax==0.7.2
$(JAXVENV)/.installed-stamp: Makefile
	@if [ -f $(JAXVENV)/.failed ]; then \
	  echo "bench: $(JAXPKGS) could not be installed before: the JAX rows will be skipped (rm -r $(JAXVENV) to try again)"; \
	elif $(PY) -m venv $(JAXVENV) && $(JAXVENV)/bin/python -m pip install -q $(JAXPKGS) numpy; then touch $@; \
	else mkdir -p $(JAXVENV) && touch $(JAXVENV)/.failed; \
	  echo "bench: could not install $(JAXPKGS): the JAX rows will be skipped (rm -r $(JAXVENV) to try again)"; fi
JAXRUN = env $$([ -f $(JAXVENV)/.installed-stamp ] && echo HEAVYHAUL_JAX_PYTHON=$(JAXVENV)/bin/python)

bench: $(STAMP) $(JAXVENV)/.installed-stamp  # every table of docs/speed.md: C baselines, lanes, threads, fixed cost, peers
	$(BIN)/python benchmarks/bench.py
	$(BIN)/python benchmarks/uneven.py
	$(BIN)/python benchmarks/located.py
	$(PYC) && $(BIN)/python benchmarks/startup.py
	$(JAXRUN) $(BIN)/python benchmarks/peers.py --no-sharp-event

bench-peers: $(STAMP) $(JAXVENV)/.installed-stamp  # with the sharp switch under rk4_event too (12 more CPU-minutes: it chatters)
	$(JAXRUN) $(BIN)/python benchmarks/peers.py

bench-startup: $(STAMP)  # the CLI's fixed cost before the first step, warm cache
	$(PYC) && $(BIN)/python benchmarks/startup.py

bench-compile: $(STAMP)  # first-call compile time of the generated kernel as the chain grows
	$(BIN)/python benchmarks/compile_scaling.py

docs: $(STAMP)  # the documentation site in site/; strict: a broken link or reference fails
	$(BIN)/mkdocs build --strict --site-dir site

clean:
	rm -rf demo report benchmarks/bin site .pytest_cache
