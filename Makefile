# tvlqg: top-level tasks. `make demo` (main job on the paper's Example 1), `make test` (all tests).
# Each area adds its own targets in mk/*.mk and appends them to C_TEST_TARGETS / DEMO_TARGETS.

PYTHON ?= python3
export PYTHONPATH := $(CURDIR)/codegen$(if $(PYTHONPATH),:$(PYTHONPATH))
BUILD ?= build

C_TEST_TARGETS :=
DEMO_TARGETS :=

-include $(sort $(wildcard mk/*.mk))

.PHONY: all test pytest demo synth-demo bench clean

all: test

test: pytest $(C_TEST_TARGETS)

pytest:
	$(PYTHON) -m pytest -q -p no:cacheprovider tests

synth-demo:
	@mkdir -p $(BUILD)
	$(PYTHON) -m tvlqg synth examples/paper_example1.toml --json $(BUILD)/paper_example1.json

demo: synth-demo $(DEMO_TARGETS)

bench:
	$(PYTHON) benchmarks/synthesis.py

clean:
	rm -rf $(BUILD)
