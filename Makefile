# Two commands for a fresh machine: `make demo` and `make test`.
# Each creates .venv when missing and installs the project (editable) with its test extras.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test test-slow test-all install clean mutation

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(STAMP): $(BIN)/python pyproject.toml
	$(BIN)/python -m pip install --quiet -e ".[test]"
	touch $(STAMP)

install: $(STAMP)

# The paper's study in its ideal world and in a realistic one (servos, sensors, delay:
# docs/realistic.md), one report each, and reports/side_by_side.html with both, design by design;
# then the paper's sliding gains against those `workbench tune` certified (docs/tuning.md).
demo: $(STAMP)
	$(BIN)/workbench compare designs/jiang2019/study.yaml designs/jiang2019/study_realistic.yaml \
		-o reports/jiang2019 -o reports/jiang2019_realistic --side-by-side reports
	$(BIN)/workbench compare designs/jiang2019/study_tuned.yaml -o reports/jiang2019_tuned
	$(BIN)/workbench compare designs/jiang2019/study_servos_tuned.yaml -o reports/jiang2019_servos_tuned
	$(BIN)/workbench compare designs/jiang2019/study_realistic_tuned.yaml -o reports/jiang2019_realistic_tuned

# The tests that fit the 5-minute budget on 2 cores; the slow ones (marked `slow`: the 30 s
# paper scenario per design in software in the loop, sanitizers, valgrind, ...) run in CI
# after them (.ci/run) or here with `make test-slow`.
test: $(STAMP)
	$(BIN)/python -m pytest -n 2 -q -m "not slow"

test-slow: $(STAMP)
	$(BIN)/python -m pytest -n 2 -q -m slow

test-all: $(STAMP)
	$(BIN)/python -m pytest -n 2 -q

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache .hypothesis

# Mutation score of the core modules (a measurement, not a CI step; docs/mutation.md).
# The modules are `only_mutate` of [tool.mutmut] in pyproject.toml (named by file stem);
# a subset: make mutation MODULES="metrics disturbances"
# mutmut works in mutants/ (git-ignored), one child process at a time, on the fast tests;
# the build cache of compiled rollouts goes there too, never into ./.workbench_cache.
MODULES ?=
MUTATION_STAMP := $(VENV)/.installed-mutation

$(MUTATION_STAMP): $(BIN)/python pyproject.toml
	$(BIN)/python -m pip install --quiet -e ".[test,mutation]"
	touch $(MUTATION_STAMP)

mutation: $(MUTATION_STAMP)
	set -f; WORKBENCH_CACHE="$(CURDIR)/mutants/.workbench_cache" \
		$(BIN)/mutmut run --max-children 1 $$($(BIN)/python tools/mutation_score.py patterns $(MODULES))
	$(BIN)/python tools/mutation_score.py report $(MODULES)
