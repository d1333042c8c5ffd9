# manipctl: `make demo` and `make test` work on a fresh machine (they create .venv themselves).
# PYTHON: 3.11, 3.12 or 3.13 (e.g. make test PYTHON=python3.13); .venv is made with it, and a .venv made
# with another version is refused (make clean first) rather than silently used.
PYTHON ?= python3.11
VENV   := .venv
PY     := $(VENV)/bin/python
PYVER  := $(shell $(PYTHON) -c 'import sys; print("%d.%d" % sys.version_info[:2])' 2>/dev/null)
STAMP  := $(VENV)/.installed-$(PYVER)

.PHONY: demo test bench install clean clean-cache chromium venv-python

venv-python:
	@test -n "$(PYVER)" || { echo "need $(PYTHON) on PATH"; exit 2; }
	@if [ -x $(PY) ]; then v=$$($(PY) -c 'import sys; print("%d.%d" % sys.version_info[:2])'); \
	  [ "$$v" = "$(PYVER)" ] || { echo "$(VENV) has Python $$v, not $(PYVER) ($(PYTHON)): run 'make clean' first"; exit 2; }; fi

$(STAMP): pyproject.toml | venv-python
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $(STAMP)

install: venv-python $(STAMP)

demo: venv-python $(STAMP)
	$(VENV)/bin/manipctl reproduce --quick --out runs/demo --overwrite

chromium:
	bash scripts/ensure-chromium.sh

# the suite on TEST_WORKERS processes (pytest-xdist; a test file stays on one worker, so its module
# fixtures are built once; the slowest files are queued first, tests/conftest.py SLOW_FILES, so xdist's
# reordering by test count is off); TEST_WORKERS=0 runs it in this process. First scripts/warm_kernels.py compiles
# the largest shared kernels (the closed loop's three specialisations, the lane batch) side by side into numba's
# cache, which both workers would otherwise need at once (one compiling, the other waiting on its lock); it never
# fails the target
TEST_WORKERS ?= 2

# compileall: manipctl's own modules as .pyc first (the editable install leaves them as sources; where the
# environment sets PYTHONDONTWRITEBYTECODE, as this machine's does, every Python process of the suite, the
# warm-up's, the Dask workers, the command-line and kill tests' ones, compiles them again from source: 3-6 %
# of the Dask and fault-injection tests' time); under a second, and only changed files after the first time
test: venv-python $(STAMP) chromium
	$(PY) -m compileall -q src >/dev/null
	$(PY) scripts/warm_kernels.py
	$(PY) -m pytest -q -n $(TEST_WORKERS) --dist loadfile --no-loadscope-reorder

bench: venv-python $(STAMP)
	$(PY) -m pip install --quiet -e '.[test,bench]'
	$(PY) benchmarks/run.py
	$(PY) benchmarks/export_bench.py

clean-cache:
	$(PY) scripts/clean_cache.py

clean:
	rm -rf $(VENV) build *.egg-info src/*.egg-info
