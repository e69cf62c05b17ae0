/*
 * libFuzzer target for the tvlqg runtime API through four generated folders linked into one
 * binary (specs in tests/fuzz/specs/): a float state-feedback controller with delays and
 * stationary gains past the horizon, a double one without delay that errors past the horizon,
 * a float output-feedback one (full estimator, two sensors) that holds its last gains, and a
 * float sensor schedule in exact mode (covariance and LDL' at run time, two sensors).
 *
 * The input is a program: each byte picks a target (bits 0-1: 0 and 1 the state-feedback
 * controllers, 2 the output-feedback one, 3 the schedule) and an action (the rest, mod 8): init, init with
 * arbitrary u_past, a step with raw bit patterns, a step with special values (NaN, +-Inf,
 * huge, subnormal, signed zero), NULL arguments, a burst of steps (past the horizon), moving k
 * near UINT32_MAX, forgetting the instance; for output feedback also measurements and missing
 * samples. Operands follow the action byte. State feedback is checked against the reference in
 * fuzz_controller.inc (status, output bits, zero output and untouched instance on error),
 * output feedback and the schedule against their contracts (fuzz_output_feedback.inc,
 * fuzz_schedule.inc). No crash, no sanitizer report, outputs finite or a status error.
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
#include "fuzz_of_of.h"
#include "fuzz_schedule.h"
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

#define FO_P(x) fuzz_of_##x
#define FO_N FUZZ_OF_N
#define FO_M FUZZ_OF_M
#define FO_Q FUZZ_OF_Q
#define FO_FULL 1
#define FO_T float
#include "fuzz_output_feedback.inc"

typedef tvlqg_sched_tables_f32 fuzz_schedule_tables_t;
#define FS_P(x) fuzz_schedule_##x
#define FS_N FUZZ_SCHEDULE_N
#define FS_M FUZZ_SCHEDULE_M
#define FS_P_ROWS FUZZ_SCHEDULE_P
#define FS_SENSORS FUZZ_SCHEDULE_SENSORS
#define FS_STEPS FUZZ_SCHEDULE_STEPS
#define FS_LEAN (FUZZ_SCHEDULE_MODE == TVLQG_SCHED_PRECOMPUTED)
#define FS_T float
#define FS_IS_ON tvlqg_sched_is_on_f32
#include "fuzz_schedule.inc"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    fz_reader r;
    fuzz_stationary_ctrl a;
    fuzz_nodelay_ctrl b;
    fuzz_stationary_fz_model ma;
    fuzz_nodelay_fz_model mb;
    fuzz_of_of c;
    fuzz_schedule_sched d;
    int c_initialised = 0, d_initialised = 0;

    r.p = data;
    r.n = size;
    (void)memset(&a, 0, sizeof a);
    (void)memset(&b, 0, sizeof b);
    (void)memset(&ma, 0, sizeof ma);
    (void)memset(&mb, 0, sizeof mb);
    (void)memset(&c, 0, sizeof c);
    (void)memset(&d, 0, sizeof d);
    while (r.n > 0U) {
        uint8_t op = fz_byte(&r);
        unsigned action = ((unsigned)op >> 2) % 8U;
        switch (op & 3U) {
        case 0U:
            fuzz_stationary_fz_op(&a, &ma, action, &r);
            break;
        case 1U:
            fuzz_nodelay_fz_op(&b, &mb, action, &r);
            break;
        case 2U:
            fuzz_of_fo_op(&c, &c_initialised, action, &r);
            break;
        default:
            fuzz_schedule_fs_op(&d, &d_initialised, action, &r);
            break;
        }
    }
    return 0;
}
