# Firmware targets (issue 6): static analysis of the runtime and of generated controllers, and
# the libFuzzer target of the runtime API. The Cortex-M builds and QEMU runs are pytest tests
# (tests/test_targets*.py), run by `make pytest`. See docs/firmware.md.

STATIC_SPECS := examples/paper_example1.toml examples/paper_example2.toml examples/auv_surfacing.toml \
                $(sort $(wildcard tests/fuzz/specs/*.toml))
FUZZ_DIR := $(BUILD)/fuzz
FUZZ_CC ?= clang
FUZZ_CFLAGS := -std=c99 -g -O1 -ffp-contract=off -Wall -Wextra -Wpedantic -Wconversion \
               -Wdouble-promotion -Wshadow -Werror \
               -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all
FUZZ_CTRLS := fuzz_stationary fuzz_nodelay
FUZZ_SMOKE_RUNS ?= 20000
# The contract target (tests/fuzz/fuzz_contract.c): the default specialised step and the sensors
# runtime (float precomputed, double runtime estimator), generated from tests/fuzz/contract/.
# tests/test_fuzz_oracles.py builds the same sources (mutated copies) with the same flags.
FUZZ_CONTRACT_GEN := $(FUZZ_DIR)/gen
FUZZ_CONTRACT_CPPFLAGS := -Itests/fuzz -I$(FUZZ_CONTRACT_GEN)/fuzz_spec -I$(FUZZ_CONTRACT_GEN)/fuzz_lqg_pre \
                          -I$(FUZZ_CONTRACT_GEN)/fuzz_lqg_rt -I$(FUZZ_CONTRACT_GEN)/fuzz_spec/runtime \
                          -I$(FUZZ_CONTRACT_GEN)/fuzz_lqg_pre/runtime
FUZZ_CONTRACT_SRCS := $(foreach c,fuzz_spec fuzz_lqg_pre fuzz_lqg_rt,$(FUZZ_CONTRACT_GEN)/$(c)/$(c).c \
                        $(FUZZ_CONTRACT_GEN)/$(c)/$(c)_data.c) \
                      $(addprefix $(FUZZ_CONTRACT_GEN)/fuzz_spec/runtime/,tvlqg_status.c tvlqg_ctrl_f32.c) \
                      $(addprefix $(FUZZ_CONTRACT_GEN)/fuzz_lqg_pre/runtime/,tvlqg_lqg_f32.c tvlqg_lqg_f64.c \
                        tvlqg_ldl_f32.c tvlqg_ldl_f64.c)
FUZZ_LONG_SECONDS ?= 600

.PHONY: static-check fuzz-build fuzz-smoke fuzz-long

static-check:
	$(PY) -m tvlqg.tools.static_check --out $(BUILD)/static $(STATIC_SPECS)

# Regenerated on every call (a second): the binary always matches the current generator. The
# state-feedback controllers use the generic step (the harness drives tvlqg_ctrl_step directly).
fuzz-build:
	@mkdir -p $(FUZZ_DIR)/gen
	@for c in $(FUZZ_CTRLS); do \
	  $(PY) -m tvlqg generate tests/fuzz/specs/$$c.toml -o $(FUZZ_DIR)/gen/$$c --force --step generic \
	    > /dev/null || exit 1; done
	$(FUZZ_CC) $(FUZZ_CFLAGS) -Itests/fuzz $(foreach c,$(FUZZ_CTRLS),-I$(FUZZ_DIR)/gen/$(c)) \
	  -I$(FUZZ_DIR)/gen/fuzz_stationary/runtime tests/fuzz/fuzz_runtime.c \
	  $(foreach c,$(FUZZ_CTRLS),$(FUZZ_DIR)/gen/$(c)/$(c).c $(FUZZ_DIR)/gen/$(c)/$(c)_data.c) \
	  $(addprefix $(FUZZ_DIR)/gen/fuzz_stationary/runtime/,tvlqg_ctrl_f32.c tvlqg_ctrl_f64.c tvlqg_status.c) \
	  -lm -o $(FUZZ_DIR)/fuzz_runtime
	@$(PY) -m tvlqg generate tests/fuzz/contract/fuzz_spec.toml -o $(FUZZ_DIR)/gen/fuzz_spec \
	  --force --quiet > /dev/null
	@$(PY) -m tvlqg generate tests/fuzz/contract/fuzz_lqg.toml -o $(FUZZ_DIR)/gen/fuzz_lqg_pre \
	  --prefix fuzz_lqg_pre --scalar float --estimator precomputed --force --quiet > /dev/null
	@$(PY) -m tvlqg generate tests/fuzz/contract/fuzz_lqg.toml -o $(FUZZ_DIR)/gen/fuzz_lqg_rt \
	  --prefix fuzz_lqg_rt --scalar double --estimator runtime --force --quiet > /dev/null
	$(FUZZ_CC) $(FUZZ_CFLAGS) $(FUZZ_CONTRACT_CPPFLAGS) tests/fuzz/fuzz_contract.c \
	  $(FUZZ_CONTRACT_SRCS) -lm -o $(FUZZ_DIR)/fuzz_contract

# Bounded and reproducible (fixed seed, fresh corpus): part of `make test`. Both targets, each a
# few seconds (fuzz_contract's runs are cheap: FUZZ_CONTRACT_SMOKE_RUNS of them).
FUZZ_CONTRACT_SMOKE_RUNS ?= 100000
fuzz-smoke: fuzz-build
	@for t in fuzz_runtime fuzz_contract; do \
	  case $$t in fuzz_contract) runs=$(FUZZ_CONTRACT_SMOKE_RUNS) ;; *) runs=$(FUZZ_SMOKE_RUNS) ;; esac; \
	  rm -rf $(FUZZ_DIR)/corpus_smoke_$$t && mkdir -p $(FUZZ_DIR)/corpus_smoke_$$t; \
	  $(FUZZ_DIR)/$$t -runs=$$runs -seed=1 -max_len=1024 -artifact_prefix=$(FUZZ_DIR)/ \
	    -print_final_stats=1 $(FUZZ_DIR)/corpus_smoke_$$t > $(FUZZ_DIR)/smoke_$$t.log 2>&1; \
	  st=$$?; if [ $$st -ne 0 ]; then tail -n 40 $(FUZZ_DIR)/smoke_$$t.log; \
	  else grep -E "^(Done|stat::number_of_executed_units|stat::peak_rss_mb)" $(FUZZ_DIR)/smoke_$$t.log; fi; \
	  echo "fuzz-smoke $$t: $$( [ $$st -eq 0 ] && echo 'no crash, no sanitizer report' || echo FAILED)"; \
	  [ $$st -eq 0 ] || exit $$st; done

# Longer run, keeping its corpus between runs (not in `make test`): FUZZ_LONG_SECONDS per target.
fuzz-long: fuzz-build
	@mkdir -p $(FUZZ_DIR)/corpus $(FUZZ_DIR)/corpus_contract
	$(FUZZ_DIR)/fuzz_runtime -max_total_time=$(FUZZ_LONG_SECONDS) -max_len=4096 -artifact_prefix=$(FUZZ_DIR)/ \
	  -print_final_stats=1 $(FUZZ_DIR)/corpus
	$(FUZZ_DIR)/fuzz_contract -max_total_time=$(FUZZ_LONG_SECONDS) -max_len=4096 -artifact_prefix=$(FUZZ_DIR)/ \
	  -print_final_stats=1 $(FUZZ_DIR)/corpus_contract

C_TEST_TARGETS += static-check fuzz-smoke
