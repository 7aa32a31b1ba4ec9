# Two commands on a fresh clone (README):  make demo   |   make test
# Each creates .venv from the package registries and installs the package into it.
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: demo test bench mutate stress venv clean

$(STAMP): requirements.txt setup.py setup.cfg package.xml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip setuptools==68.1.2 wheel
	$(PY) -m pip install --quiet -r requirements.txt
	$(PY) -m pip install --quiet --no-deps --no-build-isolation -e .
	touch $(STAMP)

venv: $(STAMP)

demo: $(STAMP)
	$(PY) -m sea_adrc_ros.tools.demo

# two workers, a test file at a time each (module fixtures such as the colcon build run once);
# every worker locks its own ROS domain ids (tests/conftest.py)
test: $(STAMP)
	$(PY) -m pytest -q -p no:cacheprovider -n 2 --dist loadfile tests

# The fragile tests (or STRESS_TESTS) in 5 random orders beside two CPU burners (devtools/stress.py)
STRESS_TESTS ?=
stress: $(STAMP)
	$(PY) devtools/stress.py $(STRESS_TESTS)

bench: $(STAMP)
	for b in benchmarks/bench_*.py; do echo "== $$b"; $(PY) $$b || exit 1; done

# Mutation score of the core (docs/testing.md): not part of `make test`. A fresh run each time;
# `mutants/` keeps the results (`$(VENV)/bin/mutmut results`, `... show NAME`).
MUTATE_STAMP := $(VENV)/.installed-mutate
MUTATE_JOBS  ?= 2

$(MUTATE_STAMP): $(STAMP) requirements-mutate.txt
	$(PY) -m pip install --quiet -r requirements-mutate.txt
	touch $(MUTATE_STAMP)

mutate: $(MUTATE_STAMP)
	rm -rf mutants && mkdir mutants
	start=$$(date +%s); OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 SEA_TEST_FOREIGN_GRAPH=0 nice -n 10 \
		$(VENV)/bin/mutmut run --max-children $(MUTATE_JOBS) > mutants/run.log 2>&1 \
		|| { tail -50 mutants/run.log; exit 1; }; \
		echo "mutmut run: $$(( $$(date +%s) - start )) s (log: mutants/run.log)"
	$(PY) devtools/mutation_summary.py

clean:
	rm -rf $(VENV) build install log out
