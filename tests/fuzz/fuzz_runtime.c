/*
 * libFuzzer target for the state-feedback runtime API (tvlqg_ctrl's generic step) through two
 * generated folders linked into one binary (specs in tests/fuzz/specs/): a float controller
 * with delays and stationary gains past the horizon, and a double one without delay that errors
 * past the horizon. The sensors runtime (tvlqg_lqg) and the specialised step are fuzzed against
 * their contract by fuzz_contract.c.
 *
 * The input is a program: each byte picks a target (bit 0) and an action (the rest, mod 8):
 * init, init with arbitrary u_past, a step with raw bit patterns, a step with special values
 * (NaN, +-Inf, huge, subnormal, signed zero), NULL arguments, a burst of steps (past the
 * horizon), moving k near UINT32_MAX, forgetting the instance. Operands follow the action byte.
 * Each is checked against the reference in fuzz_controller.inc (status, output bits, the
 * fallback output on error). No crash, no sanitizer report, outputs finite or a status error.
 *
 * Build and run: `make fuzz-smoke` (bounded, in `make test`) or `make fuzz-long`; see
 * docs/firmware.md.
 */
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fuzz_nodelay.h"
#include "fuzz_stationary.h"

#include "fuzz_reader.h"

static void fz_fail(const char *what, int line)
{
    (void)fprintf(stderr, "fuzz_runtime: check failed at line %d: %s\n", line, what);
    abort();
}

#define FZ_CHECK(cond)                                                                          \
    do {                                                                                        \
        if (!(cond)) {                                                                          \
            fz_fail(#cond, __LINE__);                                                           \
        }                                                                                       \
    } while (0)

#define FZ_P(x) fuzz_stationary_##x
#define FZ_N FUZZ_STATIONARY_N
#define FZ_M FUZZ_STATIONARY_M
#define FZ_D FUZZ_STATIONARY_D
#define FZ_STEPS FUZZ_STATIONARY_STEPS
#define FZ_T float
#define FZ_GAINS tvlqg_gains_f32
#include "fuzz_controller.inc"
#undef FZ_P
#undef FZ_N
#undef FZ_M
#undef FZ_D
#undef FZ_STEPS
#undef FZ_T
#undef FZ_GAINS

#define FZ_P(x) fuzz_nodelay_##x
#define FZ_N FUZZ_NODELAY_N
#define FZ_M FUZZ_NODELAY_M
#define FZ_D FUZZ_NODELAY_D
#define FZ_STEPS FUZZ_NODELAY_STEPS
#define FZ_T double
#define FZ_GAINS tvlqg_gains_f64
#include "fuzz_controller.inc"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    fz_reader r;
    fuzz_stationary_ctrl a;
    fuzz_nodelay_ctrl b;
    fuzz_stationary_fz_model ma;
    fuzz_nodelay_fz_model mb;

    r.p = data;
    r.n = size;
    (void)memset(&a, 0, sizeof a);
    (void)memset(&b, 0, sizeof b);
    (void)memset(&ma, 0, sizeof ma);
    (void)memset(&mb, 0, sizeof mb);
    while (r.n > 0U) {
        uint8_t op = fz_byte(&r);
        unsigned action = ((unsigned)op >> 1) % 8U;
        if ((op & 1U) == 0U) {
            fuzz_stationary_fz_op(&a, &ma, action, &r);
        } else {
            fuzz_nodelay_fz_op(&b, &mb, action, &r);
        }
    }
    return 0;
}
