# tracopt: `make run` sets everything up and runs the main job; `make test` runs the tests.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python

.PHONY: setup run test test-slow test-explore bench lint clean

setup: $(VENV)/.installed

$(VENV)/.installed: pyproject.toml scripts/setup.sh
	bash scripts/setup.sh $(PYTHON) $(VENV)
	touch $@

run: setup
	$(VENV)/bin/tracopt report --out report

test: setup
	$(PY) -m pytest

# the longest validation (100 random wheels against a brute force, ~40 min without the
# reference cache) runs last, so that a time budget (.ci/run) stops it rather than the rest
test-slow: setup
	$(PY) -m pytest -rs -m slow --ignore=tests/test_limits_random.py
	$(PY) -m pytest -rs -m slow tests/test_limits_random.py

# the slow property tests with fresh random examples (hunting for hostile inputs)
test-explore: setup
	TRACOPT_HYPOTHESIS_EXPLORE=1 $(PY) -m pytest -m slow tests/test_properties.py

bench: setup
	$(PY) benchmarks/bench_forces.py

lint: setup
	$(PY) -m ruff check tracopt tests benchmarks examples

clean:
	rm -rf $(VENV) report .pytest_cache
