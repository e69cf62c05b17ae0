# Every spec with sensors has its C in one runtime (runtime_c/tvlqg_lqg*). `make sensing-demo` solves the schedule of
# examples/wireless_process.toml (3 steps of actuation delay, a wired and a radio sensor), plots
# it, writes its float C (runtime_c/tvlqg_lqg*) and replays it bit for bit on the host, both with the
# schedule the first command wrote (--schedule: searched once).
.PHONY: sensing-demo
DEMO_TARGETS += sensing-demo

sensing-demo:
	@mkdir -p $(BUILD)
	$(TVLQG) schedule examples/wireless_process.toml --json $(BUILD)/wireless_process.json --plot $(BUILD)/wireless_process.png
	$(TVLQG) generate examples/wireless_process.toml -o $(BUILD)/wireless_process_c --scalar float --force --schedule $(BUILD)/wireless_process.json
	$(TVLQG) verify examples/wireless_process.toml --scalar float -q --schedule $(BUILD)/wireless_process.json

# Output feedback (seed 000 section 3, examples/output_feedback.toml) in the same runtime: every
# u_k, xhat_k (and P_k) bit-identical to the golden model, both scalars and compilers, both
# estimators (runtime: Lemma 2 with the multiplicative noise) and both laws; the
# demo compiles its main.c with the strict flags and runs it.
C_TEST_TARGETS += c-test-verify-of
DEMO_TARGETS += demo-of
.PHONY: c-test-verify-of demo-of
c-test-verify-of:
	@mkdir -p $(BUILD)/of
	for cc in gcc clang; do for scalar in float double; do for how in "ce runtime" "ce precomputed" "theorem3 precomputed"; do \
	    set -- $$how; \
	    $(TVLQG) verify examples/output_feedback.toml --scalar $$scalar --cc $$cc --law $$1 --estimator $$2 > $(BUILD)/of/verify.log 2>&1; rc=$$?; \
	    grep -E "^(verify|bit mismatches|RESULT)" $(BUILD)/of/verify.log; \
	    if [ $$rc -ne 0 ]; then cat $(BUILD)/of/verify.log; exit 1; fi; \
	done; done; done

demo-of:
	@mkdir -p $(BUILD)/of
	$(TVLQG) generate examples/output_feedback.toml -o $(BUILD)/of/of_f32 --scalar float --force
	cd $(BUILD)/of/of_f32 && gcc $(C_STRICT) -I. -Iruntime main.c output_feedback.c output_feedback_data.c runtime/tvlqg_lqg_f32.c runtime/tvlqg_ldl_f32.c runtime/tvlqg_status.c -o of_demo && ./of_demo

# The runtime (runtime_c/tvlqg_lqg*): cmocka tests with gcc, clang and
# ASan+UBSan, the runtime compiled with the strict warning set, cppcheck (docs/c_runtime_lqg.md)
LQG_C_SRCS := runtime_c/tvlqg_lqg_f32.c runtime_c/tvlqg_lqg_f64.c runtime_c/tvlqg_ldl_f32.c runtime_c/tvlqg_ldl_f64.c runtime_c/tvlqg_status.c
LQG_C_STRICT := -std=c99 -O2 -ffp-contract=off -Wall -Wextra -Wpedantic -Wconversion -Wdouble-promotion -Wshadow -Werror
C_TEST_TARGETS += c-test-lqg
.PHONY: c-test-lqg
c-test-lqg:
	@mkdir -p $(BUILD)/lqg_c
	for cc in gcc clang; do \
	  $$cc $(LQG_C_STRICT) -Iruntime_c -c runtime_c/tvlqg_lqg_f32.c -o $(BUILD)/lqg_c/lqg32_$$cc.o && \
	  $$cc $(LQG_C_STRICT) -Iruntime_c -Itests/c tests/c/test_lqg.c $(LQG_C_SRCS) -lcmocka -o $(BUILD)/lqg_c/test_$$cc && \
	  $(BUILD)/lqg_c/test_$$cc || exit 1; done
	gcc -std=c99 -O1 -g -fno-omit-frame-pointer -ffp-contract=off -Wall -Wextra -Werror -fsanitize=address,undefined \
	  -fno-sanitize-recover=all -Iruntime_c -Itests/c tests/c/test_lqg.c $(LQG_C_SRCS) -lcmocka -o $(BUILD)/lqg_c/test_sanitize
	$(BUILD)/lqg_c/test_sanitize
	cppcheck --quiet --enable=warning,style,portability --std=c99 --error-exitcode=1 -Iruntime_c runtime_c/tvlqg_lqg_f32.c runtime_c/tvlqg_lqg_f64.c
