# flexantenna: set-up, demo, tests and benchmarks.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
OUT := out
# The suite in parallel (pytest-xdist): one process per core, at most 4 (each test may
# start processes of its own: a pool, a Dask cluster, a served twin).  A module whose
# tests share an expensive module-scoped fixture keeps them on one worker
# (xdist_group, honoured by --dist loadgroup).  TEST_PARALLEL= runs it in one process.
TEST_PARALLEL ?= -n auto --maxprocesses 4 --dist loadgroup

.PHONY: demo test bench lint clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

# pip byte-compiles what it installs on one core; compileall does it on every core.
$(VENV)/.installed: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet --no-compile -e .
	$(BIN)/python -m compileall -q -j 0 $(VENV)/lib > /dev/null
	touch $@

$(VENV)/.installed-dev: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet --no-compile -e '.[dev]'
	$(BIN)/python -m compileall -q -j 0 $(VENV)/lib > /dev/null
	touch $(VENV)/.installed $@

demo: $(VENV)/.installed
	$(BIN)/flexantenna run --out $(OUT)
	$(BIN)/flexantenna report --out $(OUT)/model
	$(BIN)/flexantenna reproduce --repeats 1 --out $(OUT)/reproduce

test: $(VENV)/.installed-dev
	$(BIN)/ruff check src tests benchmarks examples
	$(BIN)/mypy
	$(BIN)/lint-imports --no-cache
	$(BIN)/python -m pytest -q $(TEST_PARALLEL)

bench: $(VENV)/.installed
	$(BIN)/python benchmarks/run.py --out $(OUT)/bench.json

clean:
	rm -rf $(VENV) $(OUT) .pytest_cache .mypy_cache .ruff_cache
