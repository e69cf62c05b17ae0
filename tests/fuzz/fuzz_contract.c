/*
 * libFuzzer target of the contract where the runtimes run in firmware: the default specialised
 * step of a state-feedback controller (tests/fuzz/contract/fuzz_spec.toml: delays 0-2, finite
 * limits on both inputs, hold fallback, generated without --step generic) and the sensors
 * runtime tvlqg_lqg (tests/fuzz/contract/fuzz_lqg.toml, generated twice: fuzz_lqg_pre float with
 * the precomputed estimator, fuzz_lqg_rt double with the runtime estimator).
 *
 * The input is a program: each byte picks a target (bits 0-1: 0 and 3 the specialised step, 1
 * fuzz_lqg_pre, 2 fuzz_lqg_rt) and an action (the rest, mod 8); operands follow. Unlike
 * fuzz_runtime.c there is no reference of the law: the oracles are the documented contract only
 * (docs/c_runtime.md "Contract", docs/c_runtime_lqg.md "Statuses and what they leave behind"),
 * checked after every call, each named (ORACLE_*) so that tests/test_fuzz_oracles.py can show
 * that a planted mutant of the generated code makes exactly that oracle fire:
 *
 *   status   the status is one the documentation lists for that call;
 *   k        on a usable instance every step (and track) advances step_index by exactly one
 *            (saturating at UINT32_MAX), whatever its status; init leaves it at 0;
 *   u        u_out is finite; specialised step: within [u_min, u_max] (also the zero written for
 *            a corrupted instance); lqg: all zeros on every error status;
 *   info     lqg: FALLBACK set exactly when a step on a usable instance fails; 0 when refused;
 *   next     specialised step: a normal x (|x_j| <= 2) on a ring that holds only inputs within
 *            the limits returns OK (so after a wild x, the next normal x is OK); lqg: from an
 *            instance initialised with the spec's x0 and fed normal readings only, a single wild
 *            reading (any bits, NaN, Inf, huge) is OK with finite u, and if it reset (the
 *            correction dropped) its u is bit for bit that of the same step without readings;
 *            the next normal reading is OK without RESET or FALLBACK (within one step);
 *   refused  a call on a never initialised (zeroed, 0xA5) or corrupted (ring head out of
 *            range) instance returns NOT_INITIALIZED / CORRUPT and leaves the instance's bytes
 *            unchanged (lqg: apart from info, which is 0); step_index returns 0 there (lqg) or
 *            the unchanged k.
 * Any violation calls __builtin_trap() (libFuzzer reports a crash) after one line on stderr
 * "fuzz_contract: oracle <name> failed at line <n>: <condition>".
 *
 * Build and run: `make fuzz-smoke` (bounded, in `make test`) or `make fuzz-long`.
 */
#include <float.h>
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "fuzz_lqg_pre.h"
#include "fuzz_lqg_rt.h"
#include "fuzz_spec.h"

#include "fuzz_reader.h"

static void fc_fail(const char *oracle, const char *what, int line)
{
    (void)fprintf(stderr, "fuzz_contract: oracle %s failed at line %d: %s\n", oracle, line, what);
    (void)fflush(stderr);
    __builtin_trap();
}

#define FC_CHECK(oracle, cond)                                                                  \
    do {                                                                                        \
        if (!(cond)) {                                                                          \
            fc_fail(oracle, #cond, __LINE__);                                                   \
        }                                                                                       \
    } while (0)

#define ORACLE_STATUS "status"
#define ORACLE_K "k"
#define ORACLE_U "u"
#define ORACLE_INFO "info"
#define ORACLE_NEXT "next"
#define ORACLE_REFUSED "refused"

/* The instance's state as the harness knows it from the calls it made. */
enum { FC_NOINIT = 0, FC_LIVE = 1, FC_CORRUPT = 2 };

/* ------------------------------------------------------------------------------------------ */
/* The specialised step (fuzz_spec, float).                                                    */

#define SP_N FUZZ_SPEC_N
#define SP_M FUZZ_SPEC_M
#define SP_D FUZZ_SPEC_D

typedef struct {
    fuzz_spec_ctrl c;
    float pad[4U * SP_D * SP_M]; /* room for a mutant that writes through a corrupted head */
} sp_box;

typedef struct {
    int state;
    uint32_t clean; /* the last `clean` recorded inputs are within the limits (SP_D: all) */
} sp_model;

static int sp_finite(float v)
{
    return isfinite(v) != 0;
}

static int sp_within(const float *u)
{
    uint32_t i;
    for (i = 0U; i < SP_M; ++i) {
        if (!(u[i] >= fuzz_spec_u_min[i] && u[i] <= fuzz_spec_u_max[i])) {
            return 0;
        }
    }
    return 1;
}

static int sp_all_finite(const float *v, uint32_t count)
{
    uint32_t i;
    for (i = 0U; i < count; ++i) {
        if (!sp_finite(v[i])) {
            return 0;
        }
    }
    return 1;
}

static uint32_t sp_next_k(uint32_t k)
{
    return (k == UINT32_MAX) ? k : k + 1U;
}

/* Scalars: raw bit patterns, or picks from the special values (the type's own constants). */
static float sp_scalar(fz_reader *r, int special)
{
    float v;
    if (special) {
        static const float table[] = {
            0.0f, -0.0f, 1.0f, -1.0f, 1e-30f, -1e30f, 3.4e37f, FLT_MAX, -FLT_MAX, 1e10f, -1e-10f,
            1.4e-45f, FLT_MIN,
        };
        uint8_t c = (uint8_t)(fz_byte(r) % 16U);
        if (c == 13U) {
            return NAN;
        }
        if (c == 14U) {
            return INFINITY;
        }
        if (c == 15U) {
            return -INFINITY;
        }
        return table[c];
    }
    fz_bytes(r, &v, sizeof v);
    return v;
}

/* A normal x: |x_j| <= 2 (a byte / 64). */
static void sp_normal_x(fz_reader *r, float *x)
{
    uint32_t j;
    for (j = 0U; j < SP_N; ++j) {
        x[j] = (float)(int8_t)fz_byte(r) / 64.0f;
    }
}

static int sp_is_normal(const float *x)
{
    uint32_t j;
    for (j = 0U; j < SP_N; ++j) {
        if (!(x[j] >= -2.0f && x[j] <= 2.0f)) {
            return 0;
        }
    }
    return 1;
}

/* The checks of a refused call: the documented status, the bytes unchanged. */
static void sp_check_refused(const sp_model *md, const fuzz_spec_ctrl *before,
                             const fuzz_spec_ctrl *after, tvlqg_status got)
{
    FC_CHECK(ORACLE_REFUSED, got == ((md->state == FC_NOINIT) ? TVLQG_ERR_NOT_INITIALIZED
                                                              : TVLQG_ERR_CORRUPT));
    FC_CHECK(ORACLE_REFUSED, memcmp(before, after, sizeof *before) == 0);
}

/* One step: x and u_out may be NULL. */
static void sp_step(sp_box *b, sp_model *md, const float *x, int null_out)
{
    fuzz_spec_ctrl before;
    float u[SP_M];
    uint32_t k0 = fuzz_spec_step_index(&b->c);
    tvlqg_status got;
    int normal = (x != NULL && !null_out && sp_is_normal(x));

    (void)memset(u, 0x5a, sizeof u);
    (void)memcpy(&before, &b->c, sizeof before);
    got = fuzz_spec_step(&b->c, x, null_out ? NULL : u);
    FC_CHECK(ORACLE_STATUS, got == TVLQG_OK || got == TVLQG_ERR_NULL
                                || got == TVLQG_ERR_NOT_INITIALIZED || got == TVLQG_ERR_NONFINITE_ARG
                                || got == TVLQG_ERR_NONFINITE_RESULT || got == TVLQG_ERR_PAST_HORIZON
                                || got == TVLQG_ERR_CORRUPT);
    if (md->state != FC_LIVE) {
        sp_check_refused(md, &before, &b->c, got);
        if (md->state == FC_CORRUPT && !null_out) { /* zero clamped to the limits */
            FC_CHECK(ORACLE_U, sp_all_finite(u, SP_M));
            FC_CHECK(ORACLE_U, sp_within(u));
        }
        return;
    }
    FC_CHECK(ORACLE_K, fuzz_spec_step_index(&b->c) == sp_next_k(k0));
    if (!null_out) {
        FC_CHECK(ORACLE_U, sp_all_finite(u, SP_M));
        FC_CHECK(ORACLE_U, sp_within(u));
    }
    if (x == NULL || null_out) {
        FC_CHECK(ORACLE_STATUS, got == TVLQG_ERR_NULL);
    } else if (!sp_all_finite(x, SP_N)) {
        FC_CHECK(ORACLE_STATUS, got == TVLQG_ERR_NONFINITE_ARG);
    } else if (normal && md->clean >= SP_D) {
        FC_CHECK(ORACLE_NEXT, got == TVLQG_OK);
    }
    /* the step recorded its clamped output or the (clamped) fallback */
    md->clean = (md->clean < SP_D) ? md->clean + 1U : SP_D;
}

/* applied(u): replaces the input last recorded (as given: an input outside the limits makes the
 * ring unclean for the `next` oracle until it has left the ring). */
static void sp_applied(sp_box *b, sp_model *md, const float *u)
{
    fuzz_spec_ctrl before;
    uint32_t k0 = fuzz_spec_step_index(&b->c);
    tvlqg_status got;
    (void)memcpy(&before, &b->c, sizeof before);
    got = fuzz_spec_applied(&b->c, u);
    FC_CHECK(ORACLE_STATUS, got == TVLQG_OK || got == TVLQG_ERR_NULL
                                || got == TVLQG_ERR_NOT_INITIALIZED || got == TVLQG_ERR_NONFINITE_ARG
                                || got == TVLQG_ERR_CORRUPT);
    if (md->state != FC_LIVE) {
        sp_check_refused(md, &before, &b->c, got);
        return;
    }
    FC_CHECK(ORACLE_K, fuzz_spec_step_index(&b->c) == k0);
    if (!sp_all_finite(u, SP_M)) { /* refused, nothing changes */
        FC_CHECK(ORACLE_STATUS, got == TVLQG_ERR_NONFINITE_ARG);
        FC_CHECK(ORACLE_REFUSED, memcmp(&before, &b->c, sizeof before) == 0);
        return;
    }
    FC_CHECK(ORACLE_STATUS, got == TVLQG_OK);
    if (!sp_within(u)) {
        md->clean = 0U;
    }
}

/* track(x, u): u recorded as given (NULL or not finite: the fallback), k advances. */
static void sp_track(sp_box *b, sp_model *md, const float *x, const float *u)
{
    fuzz_spec_ctrl before;
    uint32_t k0 = fuzz_spec_step_index(&b->c);
    tvlqg_status got;
    (void)memcpy(&before, &b->c, sizeof before);
    got = fuzz_spec_track(&b->c, x, u);
    FC_CHECK(ORACLE_STATUS, got == TVLQG_OK || got == TVLQG_ERR_NULL
                                || got == TVLQG_ERR_NOT_INITIALIZED || got == TVLQG_ERR_NONFINITE_ARG
                                || got == TVLQG_ERR_CORRUPT);
    if (md->state != FC_LIVE) {
        sp_check_refused(md, &before, &b->c, got);
        return;
    }
    FC_CHECK(ORACLE_K, fuzz_spec_step_index(&b->c) == sp_next_k(k0));
    if (u == NULL) {
        FC_CHECK(ORACLE_STATUS, got == TVLQG_ERR_NULL);
    } else if (!sp_all_finite(u, SP_M)) {
        FC_CHECK(ORACLE_STATUS, got == TVLQG_ERR_NONFINITE_ARG);
    } else {
        FC_CHECK(ORACLE_STATUS, got == TVLQG_OK);
        if (!sp_within(u)) {
            md->clean = 0U;
            return;
        }
    }
    md->clean = (md->clean < SP_D) ? md->clean + 1U : SP_D;
}

static void sp_op(sp_box *b, sp_model *md, unsigned action, fz_reader *r)
{
    float x[SP_N], u[SP_M], u_past[SP_D * SP_M];
    tvlqg_status got;
    uint32_t i, count;
    uint8_t c;

    switch (action) {
    case 0U: /* init with the spec's u_past */
        FC_CHECK(ORACLE_STATUS, fuzz_spec_init(&b->c) == TVLQG_OK);
        FC_CHECK(ORACLE_K, fuzz_spec_step_index(&b->c) == 0U);
        md->state = FC_LIVE;
        md->clean = SP_D;
        break;
    case 1U: /* init with arbitrary u_past */
        for (i = 0U; i < SP_D * SP_M; ++i) {
            u_past[i] = sp_scalar(r, (int)(i & 1U));
        }
        got = fuzz_spec_init_with(&b->c, u_past);
        FC_CHECK(ORACLE_STATUS, got == TVLQG_OK || got == TVLQG_ERR_NONFINITE_ARG
                                    || got == TVLQG_ERR_LIMITS);
        if (!sp_all_finite(u_past, SP_D * SP_M)) {
            FC_CHECK(ORACLE_STATUS, got == TVLQG_ERR_NONFINITE_ARG);
        } else {
            int within = 1;
            for (i = 0U; i < SP_D; ++i) {
                within = within && sp_within(u_past + i * SP_M);
            }
            FC_CHECK(ORACLE_STATUS, got == (within ? TVLQG_OK : TVLQG_ERR_LIMITS));
        }
        md->state = (got == TVLQG_OK) ? FC_LIVE : FC_NOINIT;
        md->clean = SP_D;
        if (got == TVLQG_OK) {
            FC_CHECK(ORACLE_K, fuzz_spec_step_index(&b->c) == 0U);
        }
        break;
    case 2U: /* a step with raw bit patterns */
        for (i = 0U; i < SP_N; ++i) {
            x[i] = sp_scalar(r, 0);
        }
        sp_step(b, md, x, 0);
        break;
    case 3U: /* a step with special values, then the actuator applies something else */
        for (i = 0U; i < SP_N; ++i) {
            x[i] = sp_scalar(r, 1);
        }
        sp_step(b, md, x, 0);
        c = fz_byte(r);
        if ((c & 1U) != 0U) {
            for (i = 0U; i < SP_M; ++i) {
                u[i] = sp_scalar(r, 1);
            }
            if ((c & 2U) != 0U) {
                sp_applied(b, md, u);
            } else {
                sp_track(b, md, x, u);
            }
        }
        break;
    case 4U: /* NULL pointers */
        sp_normal_x(r, x);
        FC_CHECK(ORACLE_STATUS, fuzz_spec_step(NULL, x, u) == TVLQG_ERR_NULL);
        FC_CHECK(ORACLE_STATUS, fuzz_spec_init(NULL) == TVLQG_ERR_NULL);
        FC_CHECK(ORACLE_K, fuzz_spec_step_index(NULL) == 0U);
        sp_step(b, md, NULL, 0);
        sp_step(b, md, x, 1);
        sp_track(b, md, NULL, NULL);
        break;
    case 5U: /* a burst of normal steps */
        count = (uint32_t)(fz_byte(r) % 32U);
        for (i = 0U; i < count; ++i) {
            sp_normal_x(r, x);
            sp_step(b, md, x, 0);
        }
        break;
    case 6U: /* memory corruption: the ring head out of range; or k moved (a caller field) */
        c = fz_byte(r);
        if ((c & 1U) != 0U) {
            fz_bytes(r, &count, sizeof count);
            if (md->state == FC_LIVE) {
                b->c.k = count;
            }
        } else if (md->state == FC_LIVE) {
            b->c.head = (c >= 0xF0U) ? UINT32_MAX : SP_D + ((uint32_t)c >> 1) % 4U;
            md->state = FC_CORRUPT;
        }
        break;
    default: /* forget the instance: zeroed or 0xA5 garbage */
        (void)memset(&b->c, ((fz_byte(r) & 1U) != 0U) ? 0xA5 : 0, sizeof b->c);
        md->state = FC_NOINIT;
        break;
    }
}

/* ------------------------------------------------------------------------------------------ */
/* The sensors runtime, float precomputed and double runtime.                                   */

#define FL_P(x) fuzz_lqg_pre_##x
#define FL_N FUZZ_LQG_PRE_N
#define FL_M FUZZ_LQG_PRE_M
#define FL_D FUZZ_LQG_PRE_D
#define FL_ROWS FUZZ_LQG_PRE_ROWS
#define FL_SENSORS FUZZ_LQG_PRE_SENSORS
#define FL_STEPS FUZZ_LQG_PRE_STEPS
#define FL_T float
#define FL_MAX FLT_MAX
#include "fuzz_lqg_contract.inc"
#undef FL_P
#undef FL_N
#undef FL_M
#undef FL_D
#undef FL_ROWS
#undef FL_SENSORS
#undef FL_STEPS
#undef FL_T
#undef FL_MAX

#define FL_P(x) fuzz_lqg_rt_##x
#define FL_N FUZZ_LQG_RT_N
#define FL_M FUZZ_LQG_RT_M
#define FL_D FUZZ_LQG_RT_D
#define FL_ROWS FUZZ_LQG_RT_ROWS
#define FL_SENSORS FUZZ_LQG_RT_SENSORS
#define FL_STEPS FUZZ_LQG_RT_STEPS
#define FL_T double
#define FL_MAX DBL_MAX
#include "fuzz_lqg_contract.inc"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    fz_reader r;
    sp_box a;
    sp_model ma;
    fuzz_lqg_pre_lqg b;
    fuzz_lqg_pre_fl_model mb;
    fuzz_lqg_rt_lqg c;
    fuzz_lqg_rt_fl_model mc;

    r.p = data;
    r.n = size;
    (void)memset(&a, 0, sizeof a);
    (void)memset(&ma, 0, sizeof ma);
    (void)memset(&b, 0, sizeof b);
    (void)memset(&mb, 0, sizeof mb);
    (void)memset(&c, 0, sizeof c);
    (void)memset(&mc, 0, sizeof mc);
    while (r.n > 0U) {
        uint8_t op = fz_byte(&r);
        unsigned action = ((unsigned)op >> 2) % 8U;
        switch (op & 3U) {
        case 1U:
            fuzz_lqg_pre_fl_op(&b, &mb, action, &r);
            break;
        case 2U:
            fuzz_lqg_rt_fl_op(&c, &mc, action, &r);
            break;
        default:
            sp_op(&a, &ma, action, &r);
            break;
        }
    }
    return 0;
}
