# Two commands on a fresh machine (python3, gcc, make, cmake):
#   make demo   set up .venv and run `ehatrack reproduce`
#   make test   set up .venv and run every test (pytest + the C runtime's ctest)
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
BUILD := build/csrc
BUILD_SAN := build/csrc-sanitize
OUT ?= out

.PHONY: demo test test-python test-c test-c-sanitize lint bench clean

$(STAMP): pyproject.toml setup.py $(shell find csrc/src csrc/include -name "*.[ch]")
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/ehatrack reproduce --out $(OUT)

test: test-c test-c-sanitize test-python

test-python: $(STAMP)
	$(PY) -m pytest -q $(PYTEST_ARGS)

test-c:
	cmake -S csrc -B $(BUILD) -DCMAKE_BUILD_TYPE=Release > /dev/null
	cmake --build $(BUILD) -j 2 > /dev/null
	ctest --test-dir $(BUILD) --output-on-failure

test-c-sanitize:
	cmake -S csrc -B $(BUILD_SAN) -DCMAKE_BUILD_TYPE=Debug -DEHA_SANITIZE=ON > /dev/null
	cmake --build $(BUILD_SAN) -j 2 > /dev/null
	ctest --test-dir $(BUILD_SAN) --output-on-failure

LINT_STAMP := $(VENV)/.lint-installed
C_FILES = $(shell find csrc -name "*.[ch]")

$(LINT_STAMP): $(STAMP)
	$(PY) -m pip install --quiet -e '.[lint]'
	touch $(LINT_STAMP)

# ruff (lint and format) and mypy over the Python, clang-format over the C
# (whose compiler warnings are errors in every build).
lint: $(LINT_STAMP)
	$(VENV)/bin/ruff check src tests benchmarks
	$(VENV)/bin/ruff format --check src tests benchmarks
	$(VENV)/bin/mypy
	$(VENV)/bin/clang-format --dry-run --Werror --style=file:csrc/.clang-format $(C_FILES)

bench: $(STAMP)
	for b in benchmarks/bench_*.py; do $(PY) $$b || exit 1; done

clean:
	rm -rf build $(VENV) $(OUT) src/ehatrack/runtime/_eharuntime*.so
