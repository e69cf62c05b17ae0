# C runtime and code generation: cmocka unit tests (gcc, clang, ASan+UBSan), two generated
# controllers in one binary, the install-from-wheel check, and the demo on paper Example 1.

C_BUILD := $(BUILD)/c
C_STRICT := -std=c99 -O2 -ffp-contract=off -Wall -Wextra -Wpedantic -Wconversion \
            -Wdouble-promotion -Wshadow -Werror
C_TESTFLAGS := -std=c99 -O2 -ffp-contract=off -Wall -Wextra -Werror
C_SANITIZE := -O1 -g -fno-omit-frame-pointer -fsanitize=address,undefined -fno-sanitize-recover=all
RUNTIME_DIR := runtime_c
RUNTIME_SRCS := $(RUNTIME_DIR)/tvlqg_ctrl_f32.c $(RUNTIME_DIR)/tvlqg_ctrl_f64.c $(RUNTIME_DIR)/tvlqg_status.c
RUNTIME_DEPS := $(RUNTIME_SRCS) $(RUNTIME_DIR)/tvlqg_ctrl.h $(RUNTIME_DIR)/tvlqg_ctrl_impl.inc \
                $(RUNTIME_DIR)/tvlqg_status.h
# every runtime of the family (state-feedback controller, sensors runtime, LDL' kernel, status names)
RUNTIME_ALL_SRCS := $(sort $(wildcard $(RUNTIME_DIR)/*.c))
RUNTIME_ALL_DEPS := $(RUNTIME_ALL_SRCS) $(wildcard $(RUNTIME_DIR)/*.h $(RUNTIME_DIR)/*.inc)


.PHONY: c-test-verify c-test c-test-runtime c-test-sanitize c-test-two-controllers c-test-install demo-c

.PRECIOUS: $(C_BUILD)/%/runtime.stamp

c-test: c-test-runtime c-test-sanitize c-test-two-controllers
C_TEST_TARGETS += c-test-runtime c-test-sanitize c-test-two-controllers c-test-verify c-test-install
DEMO_TARGETS += demo-c

# runtime objects compiled with the strict warning set, tests linked against them
$(C_BUILD)/%/runtime.stamp: $(RUNTIME_DEPS)
	@mkdir -p $(@D)
	for f in $(RUNTIME_SRCS); do $* $(C_STRICT) -I$(RUNTIME_DIR) -c $$f -o $(@D)/$$(basename $$f .c).o || exit 1; done
	touch $@

$(C_BUILD)/%/test_runtime: tests/c/test_runtime.c $(C_BUILD)/%/runtime.stamp
	$* $(C_TESTFLAGS) -I$(RUNTIME_DIR) $< $(C_BUILD)/$*/tvlqg_*.o -lcmocka -o $@

# one tvlqg_status for the whole family: the same failure gives the same code in every runtime,
# all runtime objects linked into one binary (strict flags; gcc, clang and ASan+UBSan)
$(C_BUILD)/%/test_status_family: tests/c/test_status_family.c tests/c/test_status_family.inc $(RUNTIME_ALL_DEPS)
	@mkdir -p $(@D)/family
	for f in $(RUNTIME_ALL_SRCS); do $* $(C_STRICT) -I$(RUNTIME_DIR) -c $$f -o $(@D)/family/$$(basename $$f .c).o || exit 1; done
	$* $(C_TESTFLAGS) -I$(RUNTIME_DIR) $< $(@D)/family/*.o -lcmocka -o $@

$(C_BUILD)/sanitize/test_status_family: tests/c/test_status_family.c tests/c/test_status_family.inc $(RUNTIME_ALL_DEPS)
	@mkdir -p $(@D)
	gcc -std=c99 -ffp-contract=off -Wall -Wextra -Werror $(C_SANITIZE) -I$(RUNTIME_DIR) $< $(RUNTIME_ALL_SRCS) -lcmocka -o $@

c-test-runtime: $(C_BUILD)/gcc/test_runtime $(C_BUILD)/clang/test_runtime \
                $(C_BUILD)/gcc/test_status_family $(C_BUILD)/clang/test_status_family \
                $(C_BUILD)/sanitize/test_status_family
	cppcheck --quiet --enable=warning,style,portability --std=c99 --error-exitcode=1 -I$(RUNTIME_DIR) $(RUNTIME_SRCS)
	$(C_BUILD)/gcc/test_runtime
	$(C_BUILD)/clang/test_runtime
	$(C_BUILD)/gcc/test_status_family
	$(C_BUILD)/clang/test_status_family
	ASAN_OPTIONS=detect_leaks=1 $(C_BUILD)/sanitize/test_status_family

$(C_BUILD)/sanitize/test_runtime: tests/c/test_runtime.c $(RUNTIME_DEPS)
	@mkdir -p $(@D)
	gcc -std=c99 -ffp-contract=off -Wall -Wextra -Werror $(C_SANITIZE) -I$(RUNTIME_DIR) $< $(RUNTIME_SRCS) -lcmocka -o $@

$(C_BUILD)/sanitize-clang/test_runtime: tests/c/test_runtime.c $(RUNTIME_DEPS)
	@mkdir -p $(@D)
	clang -std=c99 -ffp-contract=off -Wall -Wextra -Werror $(C_SANITIZE) -I$(RUNTIME_DIR) $< $(RUNTIME_SRCS) -lcmocka -o $@

c-test-sanitize: $(C_BUILD)/sanitize/test_runtime $(C_BUILD)/sanitize-clang/test_runtime
	ASAN_OPTIONS=detect_leaks=1 $(C_BUILD)/sanitize/test_runtime
	ASAN_OPTIONS=detect_leaks=0 $(C_BUILD)/sanitize-clang/test_runtime

# two generated controllers (float and double, different sizes) in one binary, sharing the
# generic step (--step generic)
TWO_DIR := $(C_BUILD)/two
$(TWO_DIR)/gen.stamp: examples/paper_example1.toml examples/paper_example2.toml $(RUNTIME_DEPS) $(wildcard templates/*.j2) $(wildcard codegen/tvlqg/*.py codegen/tvlqg/*/*.py codegen/tvlqg/*/*/*.py)
	@mkdir -p $(TWO_DIR)
	$(TVLQG) generate examples/paper_example1.toml -o $(TWO_DIR)/ex1f --prefix ex1f --scalar float --step generic --force >/dev/null
	$(TVLQG) generate examples/paper_example2.toml -o $(TWO_DIR)/ex2d --prefix ex2d --scalar double --step generic --force >/dev/null
	touch $@

c-test-two-controllers: $(TWO_DIR)/gen.stamp tests/c/test_two_controllers.c
	for cc in gcc clang; do \
	  $$cc $(C_STRICT) -c -I$(TWO_DIR)/ex1f -I$(RUNTIME_DIR) $(TWO_DIR)/ex1f/ex1f.c -o $(TWO_DIR)/ex1f_api.o && \
	  $$cc $(C_STRICT) -c -I$(TWO_DIR)/ex1f -I$(RUNTIME_DIR) $(TWO_DIR)/ex1f/ex1f_data.c -o $(TWO_DIR)/ex1f_data.o && \
	  $$cc $(C_STRICT) -c -I$(TWO_DIR)/ex2d -I$(RUNTIME_DIR) $(TWO_DIR)/ex2d/ex2d.c -o $(TWO_DIR)/ex2d_api.o && \
	  $$cc $(C_STRICT) -c -I$(TWO_DIR)/ex2d -I$(RUNTIME_DIR) $(TWO_DIR)/ex2d/ex2d_data.c -o $(TWO_DIR)/ex2d_data.o && \
	  $$cc $(C_TESTFLAGS) $(C_SANITIZE) -I$(TWO_DIR)/ex1f -I$(TWO_DIR)/ex2d -I$(RUNTIME_DIR) tests/c/test_two_controllers.c \
	    $(TWO_DIR)/ex1f/ex1f.c $(TWO_DIR)/ex1f/ex1f_data.c $(TWO_DIR)/ex2d/ex2d.c $(TWO_DIR)/ex2d/ex2d_data.c \
	    $(RUNTIME_SRCS) -lcmocka -o $(TWO_DIR)/test_two_$$cc && \
	  ASAN_OPTIONS=detect_leaks=0 $(TWO_DIR)/test_two_$$cc || exit 1; \
	done

# harness: 0 ULP on both paper examples, float and double, gcc and clang (random specs: pytest)
c-test-verify:
	@mkdir -p $(C_BUILD)
	@for spec in examples/paper_example1.toml examples/paper_example2.toml; do \
	  for scalar in float double; do for cc in gcc clang; do \
	    $(TVLQG) verify $$spec --scalar $$scalar --cc $$cc > $(C_BUILD)/verify.log 2>&1; rc=$$?; \
	    grep -E "^(verify|largest|RESULT)" $(C_BUILD)/verify.log; \
	    if [ $$rc -ne 0 ]; then cat $(C_BUILD)/verify.log; exit 1; fi; \
	  done; done; done

# `tvlqg generate` from a wheel installed into a fresh venv (templates + runtime as package data)
c-test-install:
	$(PY) tests/install_check.py $(C_BUILD)/install

# demo: generate, compile and verify paper Example 1 (float and double)
demo-c:
	@mkdir -p $(C_BUILD)/demo
	$(TVLQG) generate examples/paper_example1.toml -o $(C_BUILD)/demo/example1_f32 --prefix example1 --scalar float --force
	$(TVLQG) generate examples/paper_example1.toml -o $(C_BUILD)/demo/example1_f64 --prefix example1 --scalar double --force
	cd $(C_BUILD)/demo/example1_f32 && gcc $(C_STRICT) -I. -Iruntime main.c example1.c example1_data.c runtime/tvlqg_ctrl_f32.c runtime/tvlqg_status.c -o example1_demo && ./example1_demo
	size $(C_BUILD)/demo/example1_f32/example1_demo
	@echo "Cortex-M4F objects of example1 (float): .rodata = gain tables + descriptor, .bss = none (caller-owned instance)"
	cd $(C_BUILD)/demo/example1_f32 && arm-none-eabi-gcc $(C_STRICT) -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16 -I. -Iruntime -c example1_data.c example1.c runtime/tvlqg_ctrl_f32.c && arm-none-eabi-size -A example1_data.o | grep -E "^(section|\.rodata|\.data|\.bss)" && arm-none-eabi-size example1_data.o example1.o tvlqg_ctrl_f32.o
	$(TVLQG) verify examples/paper_example1.toml --scalar float --cc gcc
	$(TVLQG) verify examples/paper_example1.toml --scalar double --cc clang

# benchmark of the generated step (host ns/step and callgrind instructions vs a same-size dot product)
.PHONY: bench-runtime
bench-runtime:
	$(PY) benchmarks/runtime_step.py

# Monte Carlo speed: one BLAS thread (tvlqg.common.blas) against the default pool, same run
.PHONY: bench-mc
bench-mc:
	$(PY) benchmarks/monte_carlo.py
