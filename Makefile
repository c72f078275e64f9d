# SPDX-FileCopyrightText: 2026 clutch_actuator contributors
# SPDX-License-Identifier: Apache-2.0
#
#   make demo    build if needed, then run the scenarios against the simulated plant
#   make test    build if needed, then run every test (what CI runs)
#   make setup   create .venv, install the pinned packages, colcon build (idempotent)

PYTHON ?= python3.11
ifeq ($(shell command -v $(PYTHON) 2>/dev/null),)
PYTHON := python3
endif
WS := bash -c 'source scripts/env.sh && exec "$$@"' ws
PYTEST_ARGS ?=

.PHONY: setup test demo bench lint constraints clean distclean

setup:
	@$(PYTHON) scripts/workspace.py setup

test: setup
	@$(WS) python -m pytest test $(PYTEST_ARGS)

demo: setup
	@$(WS) ros2 run clutch_actuator demo --out out/demo

# Benchmarks print figures; they never fail on timing. The soak runs its quick
# mode here (its README figures come from the 30 min default: python bench/bench_soak.py).
bench: setup
	@for b in bench/*.py; do case $$b in bench/bench_soak.py) args=--quick ;; *) args= ;; esac; \
	  echo "== $$b $$args"; $(WS) python $$b $$args || exit 1; done

lint: setup
	@$(WS) python -m pytest test -m linter $(PYTEST_ARGS)

# Re-resolve requirements.in into exact pins (needs the registry).
constraints:
	rm -rf .venv-constraints && $(PYTHON) -m venv .venv-constraints
	.venv-constraints/bin/pip install -r requirements/requirements.in
	( echo '# Exact versions of every package in .venv (direct and transitive).'; \
	  echo '# A new dependency adds its pins here (sorted); '"'make constraints'"' regenerates'; \
	  echo '# the whole file from requirements.in.'; \
	  .venv-constraints/bin/pip freeze --all | grep -v '^pip==' ) > requirements/constraints.txt
	rm -rf .venv-constraints

clean:
	rm -rf build install log out .pytest_cache

distclean: clean
	rm -rf .venv
