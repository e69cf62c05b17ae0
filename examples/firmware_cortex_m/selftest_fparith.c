/* Replay adapter for the toolchain self-test: the IEEE-754 operations the controller step relies
 * on (+ - * /, two-rounding expressions that a fused multiply-add would change), plus sqrt and
 * the float<->double conversions, on pairs (a, b) from the input table. Built for the host and
 * for each target, the printed bit patterns must be identical (tests/test_targets.py). */
#include <math.h>

#include "replay.h"

#if REPLAY_IN_PER_STEP != 2 || REPLAY_OUT_PER_STEP != 8
#error "selftest_fparith: expects 2 inputs and 8 outputs per step"
#endif

int replay_init(void)
{
    return 0;
}

int replay_step(uint32_t k, const replay_scalar_t *in, replay_scalar_t *out)
{
    /* volatile keeps the compiler from folding or reassociating across statements */
    volatile replay_scalar_t a = in[0];
    volatile replay_scalar_t b = in[1];
    volatile replay_scalar_t p = a * b;
    (void)k;
    out[0] = a + b;
    out[1] = a - b;
    out[2] = p;
    out[3] = a / b;
    out[4] = p + a; /* a*b + a with two roundings */
    out[5] = (a + b) * (a - b);
#if REPLAY_SCALAR_DOUBLE
    out[6] = sqrt(fabs(a));
    out[7] = (double)(float)a * (double)(float)b;
#else
    out[6] = sqrtf(fabsf(a));
    out[7] = (float)((double)a * (double)b);
#endif
    return 0;
}
