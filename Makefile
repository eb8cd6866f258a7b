# The README's two commands. Both bootstrap whatever is missing (venv, pinned wheels, build).
#   make hop    the paper's hopping study
#   make test   ruff (scripts/lint.sh), then every test
SHELL := /bin/bash
.DEFAULT_GOAL := help
PYTEST_ARGS ?=

.PHONY: help bootstrap test test-fast test-bits hop results bench clean

help:
	@echo "make hop    run the paper's hopping study (bootstraps first)"
	@echo "make test   run ruff and every test (bootstraps first)"
	@echo "make test-fast   ruff and the tests marked neither slow nor process (tests/conftest.py)"
	@echo "make test-bits   every test with numpy's sin, exp, ... moved BIOBIPED_ULPS (1) in the last bits (scripts/bits)"
	@echo "make results   the robots x routes table, measured, into docs/results.md (scripts/results.py)"
	@echo "make bench  run the benchmarks in bench/"

bootstrap:
	@bash scripts/bootstrap.sh

test: bootstrap
	@bash scripts/lint.sh
	@bash scripts/run.sh python -m pytest tests $(PYTEST_ARGS)

test-fast: bootstrap
	@bash scripts/lint.sh
	@bash scripts/run.sh python -m pytest tests -m "not slow and not process" $(PYTEST_ARGS)

# another CPU's last bits (scripts/bits/sitecustomize.py): does any test depend on them?
test-bits: bootstrap
	@PYTHONPATH=$(CURDIR)/scripts/bits$${PYTHONPATH:+:$$PYTHONPATH} bash scripts/run.sh python -m pytest tests $(PYTEST_ARGS)

hop: bootstrap
	@BIOBIPED_ROOT=$(CURDIR) bash scripts/run.sh biobiped hop $(HOP_ARGS)

results: bootstrap
	@bash scripts/run.sh python scripts/results.py

bench: bootstrap
	@bash scripts/run.sh python bench/plant.py
	@bash scripts/run.sh python bench/control_law.py
	@bash scripts/run.sh python bench/lockstep.py
	@bash scripts/run.sh python bench/planning.py
	@bash scripts/run.sh python bench/learning.py
	@bash scripts/run.sh python bench/design.py
	@bash scripts/run.sh python bench/optimize.py
	@bash scripts/run.sh python bench/realtime.py
	@bash scripts/run.sh python bench/render.py
	@bash scripts/run.sh python bench/bags.py

clean:
	rm -rf build install log .stamps
