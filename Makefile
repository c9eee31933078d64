# Two commands do everything:  `make run` (install + tune cartpole_dqn)  and  `make test` (install + the test suite).
VENV   ?= .venv
PYTHON ?= $(shell command -v python3.11 || command -v python3)
PY      = $(VENV)/bin/python

.PHONY: setup run test quick coverage lint publish clean

setup: $(VENV)/.installed

# torch==2.13.0 first: the CPU build lies on this disk; letting pip resolve torch itself could pull a CUDA build.
$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet torch==2.13.0
	$(PY) -m pip install --quiet -e '.[test,zoo]'
	touch $@

run: setup
	$(PY) -m harness.tune cartpole_dqn

# the tests run in parallel processes, one per core (pytest-xdist); tests sharing a server or a made-once study run
# in one process (xdist_group), so each starts once
test: setup
	$(PY) -m pytest -q -n auto --dist loadgroup --durations=10

# the inner loop: everything but the tests marked slow or over 2 s at the last --record-seconds (tests/conftest.py)
quick: setup
	$(PY) -m pytest -q -n auto --dist loadgroup -m "not slow"

# line coverage of harness/ and envs/ over make test's suite, subprocesses included ([tool.coverage] in pyproject.toml);
# slower than make test (every process traced), so not part of CI
coverage: setup
	$(PY) -m coverage erase
	-$(PY) -m coverage run -m pytest -q -n auto --dist loadgroup -p no:cacheprovider
	$(PY) -m coverage combine -q
	$(PY) -m coverage report --sort=cover

# ruff (lint) and mypy (types), configured in pyproject.toml; CI runs this before the tests
lint: setup
	$(PY) -m ruff check harness envs tests examples
	$(PY) -m mypy

# every published artefact from the runs: the full suite's missing runs (complete ones are kept), then the tables,
# pictures and the README block of results/published/ (tests/test_published_agree.py checks they agree)
publish: setup
	$(PY) -m harness.benchmark full --published
	$(PY) -m harness.leaderboard --published --readme results/published/README.md

clean:
	rm -rf $(VENV) build *.egg-info
