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

.PHONY: demo docs test test-python test-c test-c-sanitize target-tools lint bench dist clean

# pip's own output is the install feedback: each package as it is collected, a bar per download
# (on a terminal), the C runtime's build; the steps around it say what is happening and for how long.
# The C runtime is built by csrc/CMakeLists.txt through scikit-build-core (incrementally, in
# build/py3-none-*); warnings are errors here and in CI, not in a user's build from source.
INSTALL_C := --config-settings=cmake.define.EHA_WERROR=ON
$(STAMP): pyproject.toml csrc/CMakeLists.txt $(wildcard csrc/cmake/*) $(shell find csrc/src csrc/include -name "*.[ch]")
	@echo "==> [1/3] creating $(VENV) (the first run takes about 2 minutes; later runs start at once)"
	$(PYTHON) -m venv $(VENV)
	@echo "==> [2/3] updating pip"
	$(PY) -m pip install --quiet --disable-pip-version-check --upgrade pip
	@echo "==> [3/3] installing ehatrack with every extra and the test tools from PyPI, building its C runtime"
	$(PY) -m pip install --disable-pip-version-check --progress-bar on $(INSTALL_C) -e '.[all,test,dist]'
	@touch $(STAMP)
	@echo "==> $(VENV) is ready"

# ehatrack lives in .venv: a newcomer's `ehatrack --help` after `make demo` was "command not found"
HOW_TO_CALL = "==> ehatrack is installed in $(VENV): call $(VENV)/bin/ehatrack --help, or run . $(VENV)/bin/activate once and then ehatrack --help"

demo: $(STAMP)
	$(VENV)/bin/ehatrack reproduce --out $(OUT)
	@echo "==> the report: $(OUT)/report.html (and report.md, the figures and results.json beside it)"
	@echo $(HOW_TO_CALL)

# regenerate the generated pages: docs/cli.md's option reference from the argument parser and
# docs/file-formats.md from the file declarations (tests/test_readme.py and test_schema_files.py check them)
docs: $(STAMP)
	$(PY) -m ehatrack.cli.reference docs/cli.md
	$(PY) -m ehatrack.cli.schema docs/file-formats.md

test: test-c test-c-sanitize test-python

# The emulated Cortex-M4F tests (tests/test_cortex_m.py, the firmware export) need the Debian
# cross toolchain and QEMU: installed here when missing and we are root with apt-get; otherwise
# those tests say they were skipped and why.  Quiet when they are present.
TARGET_PACKAGES := gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm
target-tools:
	@if ! command -v arm-none-eabi-gcc >/dev/null || ! command -v qemu-system-arm >/dev/null; then \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	    echo "==> installing $(TARGET_PACKAGES) (apt-get, for the emulated Cortex-M tests)"; \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq \
	      --no-install-recommends $(TARGET_PACKAGES) >/dev/null \
	    || echo "==> apt-get could not install them: the emulated Cortex-M tests will be skipped"; \
	  else \
	    echo "==> $(TARGET_PACKAGES) missing and not root: the emulated Cortex-M tests will be skipped"; \
	  fi; \
	fi

test-python: $(STAMP) target-tools
	$(PY) -m pytest -q $(PYTEST_ARGS)

test-c:
	cmake -S csrc -B $(BUILD) -DCMAKE_BUILD_TYPE=Release -DEHA_WERROR=ON > /dev/null
	cmake --build $(BUILD) -j 2 > /dev/null
	ctest --test-dir $(BUILD) --output-on-failure

test-c-sanitize:
	cmake -S csrc -B $(BUILD_SAN) -DCMAKE_BUILD_TYPE=Debug -DEHA_SANITIZE=ON -DEHA_WERROR=ON > /dev/null
	cmake --build $(BUILD_SAN) -j 2 > /dev/null
	ctest --test-dir $(BUILD_SAN) --output-on-failure

LINT_STAMP := $(VENV)/.lint-installed
C_FILES = $(shell find csrc -name "*.[ch]")

$(LINT_STAMP): $(STAMP)
	$(PY) -m pip install --quiet $(INSTALL_C) -e '.[all,test,dist,lint]'
	touch $(LINT_STAMP)

# ruff (lint and format) and mypy over the Python, clang-format over the C
# (whose compiler warnings are errors in every build).
lint: $(LINT_STAMP)
	$(VENV)/bin/ruff check src tests benchmarks
	$(VENV)/bin/ruff format --check src tests benchmarks
	$(VENV)/bin/mypy
	$(VENV)/bin/clang-format --dry-run --Werror --style=file:csrc/.clang-format $(C_FILES)

# What a package index gets: the sdist, and one py3-none-manylinux wheel built from that sdist
# (not from the work tree, so a file missing from the sdist fails here) and repaired by auditwheel.
# tests/test_dist.py installs it into a fresh venv and runs it (CI runs it with --runslow).
DIST ?= dist
dist: $(STAMP)
	rm -rf $(DIST) && mkdir -p $(DIST)/raw
	$(PY) -m build --outdir $(DIST)/raw .    # the sdist, then the wheel from the unpacked sdist
	mv $(DIST)/raw/ehatrack-*.tar.gz $(DIST)/
	PATH="$(abspath $(VENV))/bin:$$PATH" auditwheel repair --wheel-dir $(DIST) $(DIST)/raw/*.whl  # patchelf from the venv
	rm -r $(DIST)/raw
	ls -l $(DIST)

bench: $(STAMP)
	for b in benchmarks/bench_*.py; do $(PY) $$b || exit 1; done

clean:
	rm -rf build dist $(VENV) $(OUT) src/ehatrack/runtime/_eharuntime*.so src/ehatrack/_version.py
