# Sensor scheduling (seed 001): `make schedule-demo` solves the AUV example of section II and
# plots it; `make schedule-bench` runs benchmarks/schedule_search.py.
.PHONY: schedule-demo schedule-bench schedule-doc-plot

schedule-demo:
	@mkdir -p $(BUILD)
	$(PY) -m tvlqg schedule examples/auv_surfacing.toml --json $(BUILD)/auv_surfacing.json --plot $(BUILD)/auv_surfacing.png

schedule-doc-plot:
	$(PY) -m tvlqg schedule examples/auv_surfacing.toml --quiet --plot docs/img/auv_surfacing.png

schedule-bench:
	$(PY) benchmarks/schedule_search.py

DEMO_TARGETS += schedule-demo

# C runtime of the schedule (issue 5 item 6): cmocka tests of the float and double builds with
# gcc, clang and ASan+UBSan, and cppcheck
SCHED_C_DIR := runtime_c
SCHED_C_STRICT := -std=c99 -O2 -ffp-contract=off -Wall -Wextra -Wpedantic -Wconversion \
                  -Wdouble-promotion -Wshadow -Werror
SCHED_C_BUILD := $(BUILD)/schedule_c
SCHED_C_SRCS := $(SCHED_C_DIR)/tvlqg_sched_f32.c $(SCHED_C_DIR)/tvlqg_sched_f64.c \
                $(SCHED_C_DIR)/tvlqg_ldl_f32.c $(SCHED_C_DIR)/tvlqg_ldl_f64.c
.PHONY: c-test-schedule

c-test-schedule:
	@mkdir -p $(SCHED_C_BUILD)
	for cc in gcc clang; do \
	  for f in $(SCHED_C_SRCS); do \
	    $$cc $(SCHED_C_STRICT) -I$(SCHED_C_DIR) -c $$f -o $(SCHED_C_BUILD)/$$(basename $$f .c)_$$cc.o || exit 1; done; \
	  $$cc -std=c99 -O2 -ffp-contract=off -Wall -Wextra -Werror -I$(SCHED_C_DIR) tests/c/test_schedule_runtime.c \
	    $(SCHED_C_BUILD)/*_$$cc.o -lcmocka -o $(SCHED_C_BUILD)/test_$$cc && \
	  $(SCHED_C_BUILD)/test_$$cc || exit 1; done
	gcc -std=c99 -ffp-contract=off -Wall -Wextra -Werror -O1 -g -fno-omit-frame-pointer \
	  -fsanitize=address,undefined -fno-sanitize-recover=all -I$(SCHED_C_DIR) \
	  tests/c/test_schedule_runtime.c $(SCHED_C_SRCS) -lcmocka -o $(SCHED_C_BUILD)/test_sanitize
	$(SCHED_C_BUILD)/test_sanitize
	cppcheck --quiet --enable=warning,style,portability --std=c99 --error-exitcode=1 -I$(SCHED_C_DIR) $(SCHED_C_SRCS)

C_TEST_TARGETS += c-test-schedule
