# Every target creates .venv and installs the package into it if needed.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-stamp

.PHONY: demo test test-fast docs lint bench clean

EXTRAS := dev,pinocchio,robots,docs,mujoco,sweep,report,data,profile,ros

# uv installs the same releases as pip from PyPI, about five times as fast (12 s against
# 55-65 s for everything here, measured on the project's 2-core machine); where uv itself
# cannot be installed, pip does the work.
$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	if $(BIN)/python -m pip install --quiet uv; then \
	    $(BIN)/uv pip install --python $(BIN)/python --quiet -e '.[$(EXTRAS)]'; \
	else \
	    $(BIN)/python -m pip install --quiet --upgrade pip && \
	    $(BIN)/python -m pip install --quiet -e '.[$(EXTRAS)]'; \
	fi
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/pathfollow paper --out results/paper

# Tests that keep a wall-clock rate (marker realtime: the ROS 2 pair at 1 kHz) run alone,
# after the parallel suite, so that no other test's compilation takes their cores.
test: $(STAMP)
	$(BIN)/python -m pytest -q -n auto --dist loadfile -m "not realtime" --durations=25
	$(BIN)/python -m pytest -q -p no:xdist -m realtime --durations=5

# The edit-test loop: every test but the closed-loop simulations (marked slow).
test-fast: $(STAMP)
	$(BIN)/python -m pytest -q -n auto --dist loadfile -m "not slow and not realtime" --durations=10

# The site lands in docs/_build/html (index.html); any warning fails the build.
docs: $(STAMP)
	$(BIN)/sphinx-build -W --keep-going -b html docs docs/_build/html

lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks examples docs .ci
	$(BIN)/ruff format --check src tests benchmarks examples docs .ci

bench: $(STAMP)
	$(BIN)/python benchmarks/run.py

clean:
	rm -rf $(VENV) results .pytest_cache docs/_build docs/_generated docs/api docs/auto_examples
