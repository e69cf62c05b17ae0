# tvlqg: top-level tasks. `make demo` (main job on the paper's Example 1), `make test` (all tests).
# Both set themselves up first: the Debian packages of mk/system-packages.txt (installed when run
# as root, else the exact apt-get line and exit 2), then the checkout's own venv `.venv` with
# tvlqg installed editable (made by $(PYTHON), reused while pyproject.toml is unchanged).
# Each area adds its own targets in mk/*.mk and appends them to C_TEST_TARGETS / DEMO_TARGETS.

PYTHON ?= python3
VENV ?= .venv
# the venv's interpreter runs everything; the caller's PYTHONPATH or activated venv cannot leak in
PY := $(VENV)/bin/python
TVLQG := $(PY) -m tvlqg
unexport PYTHONPATH PYTHONHOME VIRTUAL_ENV
BUILD ?= build

C_TEST_TARGETS :=
DEMO_TARGETS :=

-include $(sort $(wildcard mk/*.mk))

.PHONY: all test test-latest lock pytest check demo synth-demo bench clean setup-demo setup-test

all: test

# set-up first, then the goals (also under make -j)
setup-demo:
	@$(PYTHON) mk/system_packages.py demo
	@$(PYTHON) mk/setup_venv.py $(VENV)

setup-test:
	@$(PYTHON) mk/system_packages.py test
	@$(PYTHON) mk/setup_venv.py $(VENV) test $(if $(LATEST),--latest)

# the whole suite against the newest versions of every Python package (not in .ci/run): drift
# shows here before a user meets it; `make lock` then pins what passed into mk/constraints.txt
test-latest:
	$(MAKE) test VENV=.venv-latest LATEST=1

lock:
	rm -rf .venv-lock
	$(PYTHON) mk/setup_venv.py .venv-lock test --lock

pytest check $(C_TEST_TARGETS): | setup-test
synth-demo $(DEMO_TARGETS): | setup-demo

test: pytest $(C_TEST_TARGETS)

# the tests on PYTEST_WORKERS processes (pytest-xdist); `make check`: all but the ones marked slow,
# a couple of minutes, for before each commit
PYTEST_WORKERS ?= 2
pytest:
	$(PY) -m pytest -q -p no:cacheprovider -n $(PYTEST_WORKERS) tests

check:
	$(PY) -m pytest -q -p no:cacheprovider -n $(PYTEST_WORKERS) -m "not slow" tests

synth-demo:
	@mkdir -p $(BUILD)
	$(TVLQG) synth examples/paper_example1.toml --json $(BUILD)/paper_example1.json

demo: synth-demo $(DEMO_TARGETS)

bench: setup-test
	$(PY) benchmarks/synthesis.py

clean:
	rm -rf $(BUILD)

distclean: clean
	rm -rf $(VENV) .venv-latest .venv-lock

bench-runtime bench-mc schedule-bench schedule-doc-plot fuzz-build fuzz-long: | setup-test
