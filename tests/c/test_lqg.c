/* cmocka tests of the scheduled LQG runtime (runtime_c/tvlqg_lqg.h), float and double builds
 * (this file includes itself once per scalar): NULL pointers, bad tables, past the horizon
 * (error and hold), missing and NaN readings (info word, not a status; precomputed: degraded),
 * errors that fall back (u = 0 pushed, k advances: bad masks, overflow, singular), a wild reading
 * that drops its correction, the gate (both modes), init_with, the entry checks (never
 * initialised, corrupted head, pointer or table mode, bad estimate in RAM), the bit-level
 * finiteness test, the CRC-32 and a step of the multiplicative / correlated noise of the runtime
 * mode (API 4) by hand, both patterns, with its gate and table checks; periodic tables (API 5:
 * the phase wraps past 2^32 steps, resets to the phase's P0). Hand-built tables:
 * n = 2, m = 1, delays 0 and 2 (d = 2), two
 * sensors of one row each, three steps, schedule {pos}, {pos, vel}, {}. */
#ifndef LQG_T
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include <cmocka.h>

#include "tvlqg_lqg.h"

static const uint8_t sched_bits[3] = {1U, 3U, 0U};
static const uint8_t sched_bad[3] = {1U, 7U, 0U}; /* bit of a third sensor */
static const uint16_t sensor_row[3] = {0U, 1U, 2U};
static const uint32_t delays[2] = {0U, 2U};
static const uint32_t K_off[4] = {0U, 2U, 6U, 6U};
static const uint32_t S_off[4] = {0U, 1U, 2U, 2U}; /* pos gated: on at k = 0 and 1 */

#define LQG_T double
#define SFX(x) x##_f64
#define TABLES tvlqg_lqg_tables_f64
#define LQG tvlqg_lqg_f64
#define BIG 1e308
#define UBITS uint64_t
#define TOP_EXPONENT_BIT 0x4000000000000000ULL
#include "test_lqg.c"
#undef LQG_T
#undef SFX
#undef TABLES
#undef LQG
#undef BIG
#undef UBITS
#undef TOP_EXPONENT_BIT

#define LQG_T float
#define SFX(x) x##_f32
#define TABLES tvlqg_lqg_tables_f32
#define LQG tvlqg_lqg_f32
#define BIG 3e38f
#define UBITS uint32_t
#define TOP_EXPONENT_BIT 0x40000000UL
#include "test_lqg.c"

static void test_crc32(void **state)
{
    /* the CRC-32/ISO-HDLC check value (zlib.crc32(b"123456789")), in both builds */
    static const uint8_t digits[9] = {'1', '2', '3', '4', '5', '6', '7', '8', '9'};
    static const uint8_t one_le[4] = {0x00U, 0x00U, 0x80U, 0x3FU}; /* 1.0f, little-endian */
    static const uint8_t w_le[4] = {0x78U, 0x56U, 0x34U, 0x12U};
    static const uint8_t d_le[8] = {0U, 0U, 0U, 0U, 0U, 0U, 0xF0U, 0x3FU}; /* 1.0 */
    const float one = 1.0f;
    const double one_d = 1.0;
    const uint32_t w = 0x12345678UL;
    const uint16_t h[2] = {0x5678U, 0x1234U};
    uint32_t a, b;
    (void)state;
    a = tvlqg_lqg_crc32_f32(TVLQG_LQG_CRC32_INIT, digits, 9U, 1U) ^ TVLQG_LQG_CRC32_INIT;
    assert_int_equal(a, 0xCBF43926UL);
    a = tvlqg_lqg_crc32_f64(TVLQG_LQG_CRC32_INIT, digits, 9U, 1U) ^ TVLQG_LQG_CRC32_INIT;
    assert_int_equal(a, 0xCBF43926UL);
    a = tvlqg_lqg_crc32_f32(TVLQG_LQG_CRC32_INIT, &one, 1U, 4U);
    b = tvlqg_lqg_crc32_f32(TVLQG_LQG_CRC32_INIT, one_le, 4U, 1U);
    assert_int_equal(a, b);
    a = tvlqg_lqg_crc32_f32(TVLQG_LQG_CRC32_INIT, &w, 1U, 4U);
    b = tvlqg_lqg_crc32_f32(TVLQG_LQG_CRC32_INIT, w_le, 4U, 1U);
    assert_int_equal(a, b);
    a = tvlqg_lqg_crc32_f32(TVLQG_LQG_CRC32_INIT, h, 2U, 2U);
    assert_int_equal(a, b); /* 0x5678, 0x1234 least significant byte first: 78 56 34 12 */
    a = tvlqg_lqg_crc32_f64(TVLQG_LQG_CRC32_INIT, &one_d, 1U, 8U);
    b = tvlqg_lqg_crc32_f64(TVLQG_LQG_CRC32_INIT, d_le, 8U, 1U);
    assert_int_equal(a, b);
}

#define BOTH(name) cmocka_unit_test(name##_f64), cmocka_unit_test(name##_f32)

int main(void)
{
    const struct CMUnitTest tests[] = {
        BOTH(test_null_pointers),
        BOTH(test_bad_tables),
        BOTH(test_first_step_by_hand),
        BOTH(test_past_horizon),
        BOTH(test_missing_readings),
        BOTH(test_errors_fall_back),
        BOTH(test_wild_reading_drops_its_correction),
        BOTH(test_gate),
        BOTH(test_init_with),
        BOTH(test_entry_checks),
        BOTH(test_bad_estimate_in_ram_is_reset),
        BOTH(test_finite_bits),
        BOTH(test_limits_by_hand),
        BOTH(test_lemma2_by_hand),
        BOTH(test_periodic),
        BOTH(test_stationary_handover),
        cmocka_unit_test(test_crc32),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}

#else /* the cases, once per scalar */

static const LQG_T SFX(Kx)[3 * 2] = {1, 1, 0.5, 0.25, 0.125, 0.5};
static const LQG_T SFX(Ku)[3 * 2] = {0, 0, 0.5, 0.25, 0.125, 1};
static const LQG_T SFX(A)[4] = {1, 0.5, 0, 1};
static const LQG_T SFX(B)[2 * 2] = {0, 1, 0.5, 0.25};
static const LQG_T SFX(C)[2 * 2] = {1, 0, 0, 1};
static const LQG_T SFX(x0)[2] = {1, 2};
static const LQG_T SFX(u_past)[2] = {0, 0};
static const LQG_T SFX(K)[6] = {0.5, 0, 0.25, 0.125, 0.5, 0.25};
static const LQG_T SFX(v_cov)[2] = {0.25, 0.5};
static const LQG_T SFX(W)[4] = {0.125, 0, 0, 0.125};
static const LQG_T SFX(P0)[4] = {1, 0, 0, 1};
static const LQG_T SFX(zero4)[4] = {0, 0, 0, 0};
static const LQG_T SFX(big)[2] = {BIG, BIG};
static const LQG_T SFX(bound)[2] = {100, 100};
static const LQG_T SFX(ubound)[1] = {10};
static const LQG_T SFX(zero_bound)[2] = {100, 0};
static const LQG_T SFX(gate4)[2] = {4, 0};   /* pos gated at NIS 4, vel not gated */
static const LQG_T SFX(gate3)[2] = {3, 0};
static const LQG_T SFX(gate_bad)[2] = {4, -1};
static const LQG_T SFX(S_inv)[2] = {1, 0.5}; /* S_pos^{-1} at k = 0 and k = 1 */

static LQG_T SFX(nan)(void)
{
    return (LQG_T)(BIG * BIG) - (LQG_T)(BIG * BIG); /* NaN without libm */
}

/* v with the top bit of its exponent flipped (0.1 becomes 3.4e37 in float, 1.8e307 in double) */
static LQG_T SFX(flip)(LQG_T v)
{
    UBITS w;
    memcpy(&w, &v, sizeof w);
    w ^= (UBITS)TOP_EXPONENT_BIT;
    memcpy(&v, &w, sizeof v);
    return v;
}

static TABLES SFX(tables)(uint32_t mode)
{
    TABLES t;
    memset(&t, 0, sizeof t);
    t.n = 2U;
    t.m = 1U;
    t.d = 2U;
    t.sensors = 2U;
    t.rows = 2U;
    t.steps = 3U;
    t.mode = mode;
    t.information = TVLQG_LQG_MEASURE_FIRST;
    t.past_horizon = TVLQG_LQG_PAST_ERROR;
    t.n_delays = 2U;
    t.sched = sched_bits;
    t.sensor_row = sensor_row;
    t.delays = delays;
    t.Kx = SFX(Kx);
    t.Ku = SFX(Ku);
    t.A = SFX(A);
    t.B = SFX(B);
    t.C = SFX(C);
    t.x0 = SFX(x0);
    t.u_past = SFX(u_past);
    if (mode == TVLQG_LQG_PRECOMPUTED) {
        t.K_off = K_off;
        t.K = SFX(K);
    } else {
        t.v_cov = SFX(v_cov);
        t.W = SFX(W);
        t.P0 = SFX(P0);
    }
    return t;
}

/* an instance with its buffers (the generated struct's job) */
typedef struct {
    LQG core;
    LQG_T u_hist[2], xhat[2], P[4], work[TVLQG_LQG_WORK_RUNTIME(2U, 2U, 1U)];
    uint32_t idx[TVLQG_LQG_INDEX(2U)];
} SFX(inst);

static tvlqg_status SFX(init)(SFX(inst) *s, const TABLES *t)
{
    return SFX(tvlqg_lqg_init)(&s->core, t, s->u_hist, s->xhat, s->P, s->work, s->idx);
}

static void SFX(test_null_pointers)(void **state)
{
    TABLES t = SFX(tables)(TVLQG_LQG_PRECOMPUTED);
    SFX(inst) s;
    LQG_T y[2] = {1, 1}, u[1] = {7};
    uint32_t info = 9U;
    (void)state;
    memset(&s, 0, sizeof s);
    assert_int_equal(SFX(tvlqg_lqg_init)(NULL, &t, s.u_hist, s.xhat, NULL, s.work, s.idx), TVLQG_ERR_NULL);
    assert_int_equal(SFX(tvlqg_lqg_init)(&s.core, NULL, s.u_hist, s.xhat, NULL, s.work, s.idx), TVLQG_ERR_NULL);
    assert_int_equal(SFX(tvlqg_lqg_init)(&s.core, &t, NULL, s.xhat, NULL, s.work, s.idx), TVLQG_ERR_NULL);
    assert_int_equal(SFX(tvlqg_lqg_init)(&s.core, &t, s.u_hist, s.xhat, NULL, s.work, NULL), TVLQG_ERR_NULL);
    assert_null(s.core.tab);
    assert_int_equal(s.core.magic, 0U);
    assert_int_equal(SFX(tvlqg_lqg_step)(NULL, y, 3U, u, &info), TVLQG_ERR_NULL);
    assert_int_equal(info, 0U);
    assert_int_equal(SFX(tvlqg_lqg_step)(&s.core, y, 3U, u, &info), TVLQG_ERR_NOT_INITIALIZED);
    assert_true(u[0] == (LQG_T)7); /* sizes unknown: not written */
    assert_int_equal(SFX(tvlqg_lqg_sensors_next)(NULL), 0U);
    assert_int_equal(SFX(tvlqg_lqg_sensors_next)(&s.core), 0U);
    assert_int_equal(SFX(tvlqg_lqg_step_index)(NULL), 0U);
    assert_int_equal(SFX(tvlqg_lqg_step_index)(&s.core), 0U);
    t = SFX(tables)(TVLQG_LQG_RUNTIME);
    assert_int_equal(SFX(tvlqg_lqg_init)(&s.core, &t, s.u_hist, s.xhat, NULL, s.work, s.idx), TVLQG_ERR_NULL);
    assert_int_equal(SFX(init)(&s, &t), TVLQG_OK);
    /* u_out NULL: the fallback all the same (the actuator gets the documented zero) */
    assert_int_equal(SFX(tvlqg_lqg_step)(&s.core, y, 3U, NULL, &info), TVLQG_ERR_NULL);
    assert_int_equal(info, TVLQG_LQG_INFO_FALLBACK);
    assert_int_equal(SFX(tvlqg_lqg_step_index)(&s.core), 1U);
    assert_true(s.u_hist[0] == (LQG_T)0 && s.core.head == 1U);
    /* y NULL while a reading is valid: the fallback */
    assert_int_equal(SFX(tvlqg_lqg_step)(&s.core, NULL, 1U, u, &info), TVLQG_ERR_NULL);
    assert_true(u[0] == (LQG_T)0);
    assert_int_equal(info, TVLQG_LQG_INFO_FALLBACK);
    assert_int_equal(s.core.k, 2U);
    assert_int_equal(SFX(init)(&s, &t), TVLQG_OK);
    assert_int_equal(SFX(tvlqg_lqg_step)(&s.core, NULL, 0U, u, &info), TVLQG_OK); /* none valid */
    assert_int_equal(info, TVLQG_LQG_INFO_MISSED);
}

static void SFX(test_bad_tables)(void **state)
{
    SFX(inst) s;
    TABLES t;
    uint32_t bad_off[4] = {0U, 2U, 4U, 4U}; /* step 1 has two rows: 4 gain values, not 2 */
    uint16_t rows_bad[3] = {0U, 1U, 1U};
    uint32_t delays_bad[2] = {0U, 3U};
    int c;
    (void)state;
    LQG_T x0_nan[2], P0_nan[4] = {1, 0, 0, 1}, up_big[2] = {0, 11};
    x0_nan[0] = 0;
    x0_nan[1] = SFX(nan)();
    P0_nan[1] = SFX(nan)();
    for (c = 0; c < 20; ++c) {
        t = SFX(tables)((c < 6 || c >= 12) ? TVLQG_LQG_PRECOMPUTED : TVLQG_LQG_RUNTIME);
        switch (c) {
        case 0: t.n = 0U; break;
        case 1: t.sensors = 33U; break;
        case 2: t.K_off = bad_off; break;
        case 3: t.sensor_row = rows_bad; break;
        case 4: t.sched = sched_bad; break;
        case 5: t.K = NULL; break;
        case 6: t.mode = 7U; break;
        case 7: t.delays = delays_bad; break;
        case 8: t.information = 2U; break;
        case 9: t.past_horizon = 5U; break;
        case 10: t.W = NULL; break;
        case 11: t.rows = 3U; break;
        case 12: t.x_bound = SFX(zero_bound); break;          /* a bound must be > 0 */
        case 13: t.gate = SFX(gate_bad); break;               /* thresholds >= 0 */
        case 14: t.gate = SFX(gate4); break;                  /* gated, no S_off */
        case 15: t.gate = SFX(gate4); t.S_off = K_off; t.S_inv = SFX(S_inv); break;
        case 16: t.x0 = x0_nan; break;
        case 17: t.x0 = SFX(big); t.x_bound = SFX(bound); break;
        case 18: t.u_past = up_big; t.u_bound = SFX(ubound); break;
        default: t = SFX(tables)(TVLQG_LQG_RUNTIME); t.P0 = P0_nan; break;
        }
        memset(&s, 0xA5, sizeof s);
        assert_int_equal(SFX(init)(&s, &t), TVLQG_ERR_CONFIG);
        assert_null(s.core.tab);
        assert_int_equal(s.core.magic, 0U);
    }
    t = SFX(tables)(TVLQG_LQG_PRECOMPUTED); /* the same gate with its offsets is accepted */
    t.gate = SFX(gate4);
    t.S_off = S_off;
    t.S_inv = SFX(S_inv);
    assert_int_equal(SFX(init)(&s, &t), TVLQG_OK);
}

static void SFX(test_first_step_by_hand)(void **state)
{
    /* k = 0 schedules pos (C row 1 0, K_0 = (0.5, 0)): xf = (1 + 0.5 (3 - 1), 2) = (2, 2);
       u = -(1*2 + 1*2 + 0) = -4; xn = A xf + B_0 u + B_2 u_{-2} = (3, 2) + (0, -4) = (3, -2) */
    TABLES t = SFX(tables)(TVLQG_LQG_PRECOMPUTED);
    SFX(inst) s;
    LQG_T y[2] = {3, 1000}, u[1];
    uint32_t info = 9U;
    (void)state;
    assert_int_equal(SFX(init)(&s, &t), TVLQG_OK);
    assert_int_equal(SFX(tvlqg_lqg_sensors_next)(&s.core), 1U);
    assert_int_equal(SFX(tvlqg_lqg_step)(&s.core, y, 3U, u, &info), TVLQG_OK);
    assert_int_equal(info, 0U);
    assert_true(u[0] == (LQG_T)-4);
    assert_true(s.xhat[0] == (LQG_T)3 && s.xhat[1] == (LQG_T)-2);
    assert_true(s.u_hist[0] == (LQG_T)-4 && s.core.head == 1U && s.core.k == 1U);
    assert_int_equal(SFX(tvlqg_lqg_step_index)(&s.core), 1U);
    assert_int_equal(SFX(tvlqg_lqg_sensors_next)(&s.core), 3U);
}

static void SFX(test_past_horizon)(void **state)
{
    TABLES t = SFX(tables)(TVLQG_LQG_RUNTIME);
    SFX(inst) s;
    LQG_T y[2] = {0.5, -0.5}, u[1], x[2];
    uint32_t info = 0U, k;
    (void)state;
    assert_int_equal(SFX(init)(&s, &t), TVLQG_OK);
    for (k = 0U; k < 3U; ++k) {
        assert_int_equal(SFX(tvlqg_lqg_step)(&s.core, y, 3U, u, &info), TVLQG_OK);
    }
    assert_int_equal(SFX(tvlqg_lqg_sensors_next)(&s.core), 0U);
    memcpy(x, s.xhat, sizeof x);
    u[0] = 5;
    k = s.core.head;
    assert_true(s.u_hist[k] != (LQG_T)0); /* u_0, about to be replaced by the fallback's 0 */
    assert_int_equal(SFX(tvlqg_lqg_step)(&s.core, y, 3U, u, &info), TVLQG_ERR_PAST_HORIZON);
    assert_true(u[0] == (LQG_T)0 && info == TVLQG_LQG_INFO_FALLBACK && s.core.k == 4U);
    assert_true(s.u_hist[k] == (LQG_T)0 && s.core.head == (k + 1U) % 2U); /* time advanced */
    assert_memory_equal(x, s.xhat, sizeof x); /* no plant data to predict with */
    assert_int_equal(SFX(tvlqg_lqg_step_index)(&s.core), 4U);
    t.past_horizon = TVLQG_LQG_PAST_HOLD;
    t.sched = sched_bits + 0; /* hold: the last step's mask (empty) and gains */
    assert_int_equal(SFX(init)(&s, &t), TVLQG_OK);
    for (k = 0U; k < 5U; ++k) {
        assert_int_equal(SFX(tvlqg_lqg_step)(&s.core, y, 3U, u, &info), TVLQG_OK);
        assert_int_equal(info, k < 3U ? 0U : TVLQG_LQG_INFO_HOLD);
    }
    assert_int_equal(s.core.k, 5U);
    assert_int_equal(SFX(tvlqg_lqg_sensors_next)(&s.core), 0U);
}

static void SFX(test_missing_readings)(void **state)
{
    SFX(inst) a, b;
    LQG_T nan_y[2], y[2] = {0.75, -0.25}, ua[1], ub[1];
    uint32_t ia = 0U, ib = 0U, mode;
    (void)state;
    nan_y[0] = (LQG_T)0.75;
    nan_y[1] = (LQG_T)(BIG * BIG) - (LQG_T)(BIG * BIG); /* NaN without libm */
    for (mode = 0U; mode < 2U; ++mode) {
        TABLES t = SFX(tables)(mode);
        const uint32_t degraded = (mode == TVLQG_LQG_PRECOMPUTED) ? TVLQG_LQG_INFO_DEGRADED : 0U;
        assert_int_equal(SFX(init)(&a, &t), TVLQG_OK);
        assert_int_equal(SFX(init)(&b, &t), TVLQG_OK);
        /* k = 0 schedules pos only: a NaN in vel's row is never read */
        assert_int_equal(SFX(tvlqg_lqg_step)(&a.core, nan_y, 3U, ua, &ia), TVLQG_OK);
        assert_int_equal(SFX(tvlqg_lqg_step)(&b.core, y, 1U, ub, &ib), TVLQG_OK);
        assert_int_equal(ia, 0U);
        assert_int_equal(ib, 0U);
        assert_memory_equal(ua, ub, sizeof ua);
        /* k = 1 schedules both: vel's NaN counts as missing, as vel not valid does */
        assert_int_equal(SFX(tvlqg_lqg_step)(&a.core, nan_y, 3U, ua, &ia), TVLQG_OK);
        assert_int_equal(SFX(tvlqg_lqg_step)(&b.core, y, 1U, ub, &ib), TVLQG_OK);
        assert_int_equal(ia, TVLQG_LQG_INFO_MISSED | TVLQG_LQG_INFO_NONFINITE | degraded);
        assert_int_equal(ib, TVLQG_LQG_INFO_MISSED | degraded);
        assert_memory_equal(ua, ub, sizeof ua);
        assert_memory_equal(a.xhat, b.xhat, sizeof a.xhat);
        if (mode == TVLQG_LQG_RUNTIME) {
            assert_memory_equal(a.P, b.P, sizeof a.P);
        }
    }
}

static void SFX(test_errors_fall_back)(void **state)
{
    SFX(inst) s;
    TABLES t = SFX(tables)(TVLQG_LQG_PRECOMPUTED);
    LQG_T y[2] = {1, 1}, u[1];
    uint32_t info = 0U;
    (void)state;
    assert_int_equal(SFX(init)(&s, &t), TVLQG_OK);
    u[0] = 3;
    /* a bad mask: u = 0 pushed, xhat predicted with u_0 = 0 and no reading:
       A x0 + B_0 0 + B_2 u_{-2} = (1 + 0.5 * 2, 2) + 0 + 0 = (2, 2) */
    assert_int_equal(SFX(tvlqg_lqg_step)(&s.core, y, 4U, u, &info), TVLQG_ERR_MASK);
    assert_true(u[0] == (LQG_T)0 && info == TVLQG_LQG_INFO_FALLBACK);
    assert_true(s.xhat[0] == (LQG_T)2 && s.xhat[1] == (LQG_T)2);
    assert_true(s.u_hist[0] == (LQG_T)0 && s.core.head == 1U && s.core.k == 1U);
    assert_int_equal(SFX(tvlqg_lqg_sensors_next)(&s.core), 3U);
    /* u = -(BIG + BIG) overflows; the prediction x0_0 + 0.5 x0_1 = 1.5 BIG overflows in float
       (4.5e38), not in double (1.5e308): then the prior */
    t.x0 = SFX(big);
    assert_int_equal(SFX(init)(&s, &t), TVLQG_OK);
    assert_int_equal(SFX(tvlqg_lqg_step)(&s.core, y, 0U, u, &info), TVLQG_ERR_NONFINITE_RESULT);
    assert_true(u[0] == (LQG_T)0 && s.core.k == 1U && s.core.head == 1U);
    if (SFX(tvlqg_lqg_finite)(BIG + BIG * (LQG_T)0.5)) {
        assert_int_equal(info, TVLQG_LQG_INFO_FALLBACK);
        assert_true(s.xhat[0] == BIG + BIG * (LQG_T)0.5 && s.xhat[1] == BIG);
    } else {
        assert_int_equal(info, TVLQG_LQG_INFO_FALLBACK | TVLQG_LQG_INFO_RESET);
        assert_true(s.xhat[0] == BIG && s.xhat[1] == BIG);
    }
    t = SFX(tables)(TVLQG_LQG_RUNTIME); /* P0 = 0 and v_cov = 0: S = 0 is singular */
    t.P0 = SFX(zero4);
    t.v_cov = SFX(zero4);
    assert_int_equal(SFX(init)(&s, &t), TVLQG_OK);
    assert_int_equal(SFX(tvlqg_lqg_step)(&s.core, y, 3U, u, &info), TVLQG_ERR_SINGULAR);
    assert_int_equal(info, TVLQG_LQG_INFO_FALLBACK | TVLQG_LQG_INFO_RESET);
    assert_int_equal(s.core.k, 1U);
    assert_true(s.xhat[0] == (LQG_T)1 && s.xhat[1] == (LQG_T)2 && s.u_hist[0] == (LQG_T)0);
    assert_int_equal(SFX(tvlqg_lqg_step)(&s.core, y, 0U, u, &info), TVLQG_OK); /* no reading */
    assert_int_equal(info, TVLQG_LQG_INFO_MISSED);
}

/* A finite but wild reading (0.1 with its exponent's top bit flipped) moves the estimate beyond
   x_bound: its correction is dropped, so the step is the one without the reading, u is finite,
   and the next normal reading is a normal step. Both modes, both patterns. */
static void SFX(test_wild_reading_drops_its_correction)(void **state)
{
    SFX(inst) a, b;
    LQG_T wild[2], y[2] = {0.75, -0.25}, ua[1], ub[1];
    uint32_t ia = 0U, ib = 0U, mode, pattern, k;
    (void)state;
    wild[0] = SFX(flip)((LQG_T)0.1);
    wild[1] = (LQG_T)1;
    assert_true(wild[0] > (LQG_T)1e30);
    for (mode = 0U; mode < 2U; ++mode) {
        for (pattern = 0U; pattern < 2U; ++pattern) {
            TABLES t = SFX(tables)(mode);
            const uint32_t degraded = (mode == TVLQG_LQG_PRECOMPUTED) ? TVLQG_LQG_INFO_DEGRADED : 0U;
            t.information = pattern;
            t.x_bound = SFX(bound);
            assert_int_equal(SFX(init)(&a, &t), TVLQG_OK);
            assert_int_equal(SFX(init)(&b, &t), TVLQG_OK);
            assert_int_equal(SFX(tvlqg_lqg_step)(&a.core, wild, 3U, ua, &ia), TVLQG_OK);
            assert_int_equal(SFX(tvlqg_lqg_step)(&b.core, wild, 0U, ub, &ib), TVLQG_OK);
            assert_int_equal(ia, TVLQG_LQG_INFO_RESET | TVLQG_LQG_INFO_MISSED | degraded);
            assert_int_equal(ib, TVLQG_LQG_INFO_MISSED | degraded);
            assert_true(SFX(tvlqg_lqg_finite)(ua[0]));
            assert_memory_equal(ua, ub, sizeof ua);
            assert_memory_equal(a.xhat, b.xhat, sizeof a.xhat);
            if (mode == TVLQG_LQG_RUNTIME) {
                assert_memory_equal(a.P, b.P, sizeof a.P);
            }
            for (k = 1U; k < 3U; ++k) { /* normal readings: normal steps */
                assert_int_equal(SFX(tvlqg_lqg_step)(&a.core, y, 3U, ua, &ia), TVLQG_OK);
                assert_int_equal(SFX(tvlqg_lqg_step)(&b.core, y, 3U, ub, &ib), TVLQG_OK);
                assert_int_equal(ia, 0U);
                assert_memory_equal(ua, ub, sizeof ua);
            }
        }
    }
}

static void SFX(test_gate)(void **state)
{
    SFX(inst) a, b, w;
    TABLES tg = SFX(tables)(TVLQG_LQG_PRECOMPUTED), t0 = SFX(tables)(TVLQG_LQG_PRECOMPUTED);
    LQG_T y[2] = {3, 0}, ua[1], ub[1];
    uint32_t ia = 0U, ib = 0U;
    (void)state;
    tg.gate = SFX(gate4);
    tg.S_off = S_off;
    tg.S_inv = SFX(S_inv);
    assert_int_equal(SFX(init)(&a, &tg), TVLQG_OK);
    assert_int_equal(SFX(init)(&b, &t0), TVLQG_OK);
    assert_int_equal(SFX(init)(&w, &tg), TVLQG_OK);
    /* k = 0: e = 3 - 1 = 2, NIS = 1 * 2 * 2 = 4 <= 4: kept, the ungated step */
    assert_int_equal(SFX(tvlqg_lqg_step)(&a.core, y, 3U, ua, &ia), TVLQG_OK);
    assert_int_equal(SFX(tvlqg_lqg_step)(&b.core, y, 3U, ub, &ib), TVLQG_OK);
    assert_int_equal(ia, 0U);
    assert_memory_equal(ua, ub, sizeof ua);
    assert_memory_equal(a.xhat, b.xhat, sizeof a.xhat);
    /* k = 1: xhat = (3, -2), e = 6 - 3 = 3, NIS = 0.5 * 9 = 4.5 > 4: pos is an outlier, counted
       as missing (vel, not gated, is used): the step with pos not valid */
    y[0] = 6;
    y[1] = 0.5;
    assert_int_equal(SFX(tvlqg_lqg_step)(&a.core, y, 3U, ua, &ia), TVLQG_OK);
    assert_int_equal(SFX(tvlqg_lqg_step)(&b.core, y, 2U, ub, &ib), TVLQG_OK);
    assert_int_equal(ia, TVLQG_LQG_INFO_OUTLIER | TVLQG_LQG_INFO_MISSED | TVLQG_LQG_INFO_DEGRADED);
    assert_int_equal(ib, TVLQG_LQG_INFO_MISSED | TVLQG_LQG_INFO_DEGRADED);
    assert_memory_equal(ua, ub, sizeof ua);
    assert_memory_equal(a.xhat, b.xhat, sizeof a.xhat);
    /* a reading whose NIS overflows is an outlier, not a reset */
    y[0] = BIG;
    assert_int_equal(SFX(tvlqg_lqg_step)(&w.core, y, 3U, ua, &ia), TVLQG_OK);
    assert_int_equal(ia, TVLQG_LQG_INFO_OUTLIER | TVLQG_LQG_INFO_MISSED | TVLQG_LQG_INFO_DEGRADED);
    assert_true(w.xhat[0] == (LQG_T)2 && w.xhat[1] == (LQG_T)-1); /* the step without pos */
    /* runtime mode: S_pos = P0_00 + v = 1 + 0.25, e = 2: NIS = 2 * (2 / 1.25) = 3.2 */
    tg = SFX(tables)(TVLQG_LQG_RUNTIME);
    t0 = SFX(tables)(TVLQG_LQG_RUNTIME);
    tg.gate = SFX(gate3);
    y[0] = 3;
    assert_int_equal(SFX(init)(&a, &tg), TVLQG_OK);
    assert_int_equal(SFX(init)(&b, &t0), TVLQG_OK);
    assert_int_equal(SFX(tvlqg_lqg_step)(&a.core, y, 3U, ua, &ia), TVLQG_OK);
    assert_int_equal(SFX(tvlqg_lqg_step)(&b.core, y, 0U, ub, &ib), TVLQG_OK);
    assert_int_equal(ia, TVLQG_LQG_INFO_OUTLIER | TVLQG_LQG_INFO_MISSED);
    assert_memory_equal(ua, ub, sizeof ua);
    assert_memory_equal(a.xhat, b.xhat, sizeof a.xhat);
    assert_memory_equal(a.P, b.P, sizeof a.P);
    tg.gate = SFX(gate4); /* 3.2 <= 4: kept */
    assert_int_equal(SFX(init)(&a, &tg), TVLQG_OK);
    assert_int_equal(SFX(init)(&b, &t0), TVLQG_OK);
    assert_int_equal(SFX(tvlqg_lqg_step)(&a.core, y, 3U, ua, &ia), TVLQG_OK);
    assert_int_equal(SFX(tvlqg_lqg_step)(&b.core, y, 3U, ub, &ib), TVLQG_OK);
    assert_int_equal(ia, 0U);
    assert_memory_equal(ua, ub, sizeof ua);
    assert_memory_equal(a.P, b.P, sizeof a.P);
}

static void SFX(test_init_with)(void **state)
{
    SFX(inst) s;
    TABLES t = SFX(tables)(TVLQG_LQG_RUNTIME);
    LQG_T x0[2] = {5, -5}, up[2] = {1, -1}, bad_x[2] = {0, 0}, bad_u[2] = {0, 0}, u[1];
    uint32_t info = 0U;
    (void)state;
    t.x_bound = SFX(bound);
    t.u_bound = SFX(ubound);
    assert_int_equal(SFX(tvlqg_lqg_init_with)(&s.core, &t, s.u_hist, s.xhat, s.P, s.work, s.idx,
                                              x0, up), TVLQG_OK);
    assert_memory_equal(s.xhat, x0, sizeof x0);
    assert_memory_equal(s.u_hist, up, sizeof up);
    assert_int_equal(s.core.magic, TVLQG_LQG_MAGIC);
    bad_x[1] = SFX(nan)();
    assert_int_equal(SFX(tvlqg_lqg_init_with)(&s.core, &t, s.u_hist, s.xhat, s.P, s.work, s.idx,
                                              bad_x, NULL), TVLQG_ERR_NONFINITE_ARG);
    assert_int_equal(s.core.magic, 0U);
    assert_int_equal(SFX(tvlqg_lqg_step)(&s.core, x0, 0U, u, &info), TVLQG_ERR_NOT_INITIALIZED);
    bad_x[1] = (LQG_T)101; /* beyond x_bound */
    assert_int_equal(SFX(tvlqg_lqg_init_with)(&s.core, &t, s.u_hist, s.xhat, s.P, s.work, s.idx,
                                              bad_x, NULL), TVLQG_ERR_RANGE);
    bad_u[0] = BIG; /* FLT_MAX-like: finite, beyond u_bound */
    assert_int_equal(SFX(tvlqg_lqg_init_with)(&s.core, &t, s.u_hist, s.xhat, s.P, s.work, s.idx,
                                              NULL, bad_u), TVLQG_ERR_RANGE);
    bad_u[0] = SFX(nan)();
    assert_int_equal(SFX(tvlqg_lqg_init_with)(&s.core, &t, s.u_hist, s.xhat, s.P, s.work, s.idx,
                                              NULL, bad_u), TVLQG_ERR_NONFINITE_ARG);
    assert_null(s.core.tab);
    t.u_bound = NULL; /* without a bound: finiteness only */
    bad_u[0] = BIG;
    assert_int_equal(SFX(tvlqg_lqg_init_with)(&s.core, &t, s.u_hist, s.xhat, s.P, s.work, s.idx,
                                              NULL, bad_u), TVLQG_OK);
    assert_int_equal(SFX(tvlqg_lqg_init_with)(&s.core, &t, s.u_hist, s.xhat, s.P, s.work, s.idx,
                                              NULL, NULL), TVLQG_OK);
    assert_memory_equal(s.xhat, SFX(x0), sizeof s.xhat);
    assert_memory_equal(s.u_hist, SFX(u_past), sizeof s.u_hist);
}

/* A never initialised instance and every corruption the entry checks see: refused, nothing
   changes (not even u_out). */
static void SFX(test_entry_checks)(void **state)
{
    SFX(inst) s, copy;
    TABLES t = SFX(tables)(TVLQG_LQG_RUNTIME);
    LQG_T y[2] = {1, 1}, u[1];
    uint32_t info = 5U, c;
    (void)state;
    memset(&s, 0xA5, sizeof s);
    u[0] = 7;
    assert_int_equal(SFX(tvlqg_lqg_step)(&s.core, y, 3U, u, &info), TVLQG_ERR_NOT_INITIALIZED);
    assert_true(u[0] == (LQG_T)7 && info == 0U);
    assert_int_equal(SFX(tvlqg_lqg_sensors_next)(&s.core), 0U);
    assert_int_equal(SFX(tvlqg_lqg_step_index)(&s.core), 0U);
    s.core.magic = TVLQG_LQG_MAGIC; /* the magic word alone is not enough: the check word */
    assert_int_equal(SFX(tvlqg_lqg_step)(&s.core, y, 3U, u, &info), TVLQG_ERR_CORRUPT);
    assert_int_equal(SFX(tvlqg_lqg_sensors_next)(&s.core), 0U);
    for (c = 0U; c < 6U; ++c) {
        assert_int_equal(SFX(init)(&s, &t), TVLQG_OK);
        assert_int_equal(SFX(tvlqg_lqg_step)(&s.core, y, 3U, u, &info), TVLQG_OK);
        switch (c) {
        case 0: s.core.head = 2U; break;            /* d = 2: rows 0 and 1 */
        case 1: s.core.head = 0xFFFFFFFFUL; break;
        case 2: s.core.xhat = s.u_hist; break;      /* a pointer word changed */
        case 3: s.core.tab = &t; t.mode = 9U; break;
        case 4: t.information = 3U; break;
        default: s.core.u_hist = NULL; break;
        }
        memcpy(&copy, &s, sizeof s);
        u[0] = 7;
        assert_int_equal(SFX(tvlqg_lqg_step)(&s.core, y, 3U, u, &info), TVLQG_ERR_CORRUPT);
        assert_true(u[0] == (LQG_T)7 && info == 0U);
        assert_memory_equal(&copy, &s, sizeof s);
        assert_int_equal(SFX(tvlqg_lqg_step_index)(&s.core), 0U); /* the same entry checks */
        assert_int_equal(SFX(tvlqg_lqg_sensors_next)(&s.core), 0U);
        t = SFX(tables)(TVLQG_LQG_RUNTIME);
    }
}

/* An estimate found out of range or not finite at the step's entry (RAM corruption) restarts
   from the prior: the step equals the first step of a fresh instance. */
static void SFX(test_bad_estimate_in_ram_is_reset)(void **state)
{
    SFX(inst) a, b;
    TABLES t = SFX(tables)(TVLQG_LQG_RUNTIME);
    LQG_T y[2] = {0.5, 0.25}, ua[1], ub[1];
    uint32_t ia = 0U, ib = 0U, c;
    (void)state;
    t.x_bound = SFX(bound);
    for (c = 0U; c < 3U; ++c) {
        assert_int_equal(SFX(init)(&a, &t), TVLQG_OK);
        assert_int_equal(SFX(init)(&b, &t), TVLQG_OK);
        if (c == 0U) {
            a.xhat[0] = SFX(nan)();
        } else if (c == 1U) {
            a.xhat[1] = (LQG_T)1000;
        } else {
            a.P[3] = SFX(nan)();
        }
        assert_int_equal(SFX(tvlqg_lqg_step)(&a.core, y, 3U, ua, &ia), TVLQG_OK);
        assert_int_equal(SFX(tvlqg_lqg_step)(&b.core, y, 3U, ub, &ib), TVLQG_OK);
        assert_int_equal(ia, TVLQG_LQG_INFO_RESET);
        assert_int_equal(ib, 0U);
        assert_memory_equal(ua, ub, sizeof ua);
        assert_memory_equal(a.xhat, b.xhat, sizeof a.xhat);
        assert_memory_equal(a.P, b.P, sizeof a.P);
    }
}

/* Actuator limits (API 3): the first step by hand (u = -4) clamped to u_min = -1 and pushed, the
   prediction with the clamped input; applied(0.5) corrects it by B_0 (0.5 - (-1)); the hold
   fallback outputs the applied input; track pushes its input as given; bad limits refused. */
static void SFX(test_limits_by_hand)(void **state)
{
    static const LQG_T lo[1] = {-1}, hi[1] = {1}, lo_bad[1] = {1}, lo_half[1] = {0.5};
    TABLES t = SFX(tables)(TVLQG_LQG_PRECOMPUTED);
    SFX(inst) s;
    LQG_T y[2] = {3, 1000}, u[1], ua[1] = {0.5}, ut[1] = {5}, up[2] = {0, 2}, lo_nan[1];
    uint32_t info = 0U;
    int c;
    (void)state;
    t.u_min = lo;
    t.u_max = hi;
    t.on_error = TVLQG_LQG_ON_ERROR_HOLD;
    assert_int_equal(SFX(init)(&s, &t), TVLQG_OK);
    assert_int_equal(SFX(tvlqg_lqg_step)(&s.core, y, 3U, u, &info), TVLQG_OK);
    assert_int_equal(info, TVLQG_LQG_INFO_CLAMPED);
    assert_true(u[0] == (LQG_T)-1 && s.u_hist[0] == (LQG_T)-1);
    assert_true(s.xhat[0] == (LQG_T)3 && s.xhat[1] == (LQG_T)1); /* (3, 2) + B_0 (-1) */
    assert_int_equal(SFX(tvlqg_lqg_applied)(&s.core, ua), TVLQG_OK);
    assert_true(s.u_hist[0] == (LQG_T)0.5);
    assert_true(s.xhat[0] == (LQG_T)3 && s.xhat[1] == (LQG_T)2.5); /* + B_0 (0.5 + 1) */
    ua[0] = SFX(nan)();
    assert_int_equal(SFX(tvlqg_lqg_applied)(&s.core, ua), TVLQG_ERR_NONFINITE_ARG);
    assert_true(s.u_hist[0] == (LQG_T)0.5 && s.xhat[1] == (LQG_T)2.5);
    assert_int_equal(SFX(tvlqg_lqg_step)(&s.core, y, 4U, u, &info), TVLQG_ERR_MASK);
    assert_true(u[0] == (LQG_T)0.5 && info == TVLQG_LQG_INFO_FALLBACK); /* held, clamped */
    assert_true(s.u_hist[1] == (LQG_T)0.5 && s.core.k == 2U);
    assert_int_equal(SFX(tvlqg_lqg_track)(&s.core, y, 0U, ut, &info), TVLQG_OK);
    assert_true(s.u_hist[0] == (LQG_T)5 && s.core.k == 3U); /* as given, not clamped */
    /* k = 3 = steps: past the horizon (policy error) first; the held 5, clamped, is pushed */
    assert_int_equal(SFX(tvlqg_lqg_track)(&s.core, y, 0U, NULL, &info), TVLQG_ERR_PAST_HORIZON);
    assert_true(s.u_hist[1] == (LQG_T)1 && info == TVLQG_LQG_INFO_FALLBACK);
    assert_int_equal(SFX(tvlqg_lqg_init_with)(&s.core, &t, s.u_hist, s.xhat, s.P, s.work, s.idx,
                                              NULL, up), TVLQG_ERR_LIMITS);
    assert_int_equal(s.core.magic, 0U);
    lo_nan[0] = SFX(nan)();
    for (c = 0; c < 4; ++c) {
        TABLES b = t;
        switch (c) {
        case 0: b.u_min = lo_nan; break;
        case 1: b.u_min = lo_bad; break;                /* u_min >= u_max */
        case 2: b.on_error = 2U; break;
        default: b.u_min = lo_half; break;              /* the tables' u_past = 0 below it */
        }
        assert_int_equal(SFX(init)(&s, &b), TVLQG_ERR_CONFIG);
    }
}

static void SFX(test_finite_bits)(void **state)
{
    LQG_T tiny = (LQG_T)1;
    int i;
    (void)state;
    for (i = 0; i < 1100 && tiny / (LQG_T)2 > (LQG_T)0; ++i) {
        tiny = tiny / (LQG_T)2; /* the smallest subnormal */
    }
    assert_true(SFX(tvlqg_lqg_finite)((LQG_T)0) && SFX(tvlqg_lqg_finite)(-(LQG_T)0));
    assert_true(SFX(tvlqg_lqg_finite)(BIG) && SFX(tvlqg_lqg_finite)(-BIG));
    assert_true(SFX(tvlqg_lqg_finite)(tiny) && SFX(tvlqg_lqg_finite)(SFX(flip)((LQG_T)0.1)));
    assert_false(SFX(tvlqg_lqg_finite)(BIG * BIG));
    assert_false(SFX(tvlqg_lqg_finite)(-(BIG * BIG)));
    assert_false(SFX(tvlqg_lqg_finite)(SFX(nan)()));
    assert_false(SFX(tvlqg_lqg_finite)(SFX(flip)((LQG_T)1.5))); /* exponent all ones: NaN */
}

/* API 4, runtime mode, k = 0 (pos read, y = 3): Cbar_pos = (0.5, 0), g_var = (1.5, 0), Abar =
   [[0.5, 0], [0, 0]], Bbar_0 = (0.5, 0)', Bbar_2 = 0, phi2 = 0.5, rho = (0.125, 0).
   S = C P C' + g_var Cbar (P + x x') Cbar' + V = 1 + 1.5 * 0.25 * (1 + 1) + 0.25 = 2, e = 2.
   Measure first: K = (0.5, 0), xf = (2, 2), u = -4, Pf = diag(0.5, 1), xn = (3, -2),
   a = Abar xf + Bbar_0 u = (-1, 0), P' = A Pf A' + W + phi2 (Abar Pf Abar' + a a') + a rho' +
   rho a' = [[0.875 + 0.5625 - 0.25, 0.5], [0.5, 1.125]].
   Control first with wv_cov = [[0.5, 0], [0, 0]]: u = -3, G = A Pc + M_r = (1.5, 0), L = (0.75,
   0), xn = A x + B_0 u + L e = (3.5, -1), a = (0.5 - 1.5, 0) = (-1, 0), P' = A P A' + W +
   phi2 (Abar P Abar' + a a') + a rho' + rho a' - L G' = [[1.375 + 0.625 - 0.25 - 1.125, 0.5],
   [0.5, 1.125]]. Every value dyadic: exact in float and double. */
static const LQG_T SFX(Abar)[4] = {0.5, 0, 0, 0};
static const LQG_T SFX(Bbar)[2 * 2] = {0.5, 0, 0, 0};
static const LQG_T SFX(phi2)[1] = {0.5};
static const LQG_T SFX(rho)[2] = {0.125, 0};
static const LQG_T SFX(Cbar)[2 * 2] = {0.5, 0, 0, 0};
static const LQG_T SFX(g_var)[2] = {1.5, 0};
static const LQG_T SFX(g_var_bad)[2] = {1.5, -1};
static const LQG_T SFX(phi2_bad)[1] = {-0.5};
static const LQG_T SFX(wv_cov)[2 * 2] = {0.5, 0, 0, 0};
static const LQG_T SFX(gate2_5)[2] = {2.5, 0}; /* NIS 4 / 2 = 2 kept; without the term 3.2 */

static TABLES SFX(noisy)(uint32_t information)
{
    TABLES t = SFX(tables)(TVLQG_LQG_RUNTIME);
    t.information = information;
    t.Abar = SFX(Abar);
    t.Bbar = SFX(Bbar);
    t.phi2 = SFX(phi2);
    t.rho = SFX(rho);
    t.Cbar = SFX(Cbar);
    t.g_var = SFX(g_var);
    if (information == TVLQG_LQG_CONTROL_FIRST) {
        t.wv_cov = SFX(wv_cov);
    }
    return t;
}

static void SFX(test_lemma2_by_hand)(void **state)
{
    SFX(inst) s;
    TABLES t;
    LQG_T y[2] = {3, 1000}, u[1];
    uint32_t info = 9U;
    int c, g;
    (void)state;
    for (g = 0; g < 2; ++g) { /* without, then with the gate (the S of the term keeps it) */
        t = SFX(noisy)(TVLQG_LQG_MEASURE_FIRST);
        t.gate = (g == 1) ? SFX(gate2_5) : NULL;
        assert_int_equal(SFX(init)(&s, &t), TVLQG_OK);
        assert_int_equal(SFX(tvlqg_lqg_step)(&s.core, y, 3U, u, &info), TVLQG_OK);
        assert_int_equal(info, 0U);
        assert_true(u[0] == (LQG_T)-4 && s.xhat[0] == (LQG_T)3 && s.xhat[1] == (LQG_T)-2);
        assert_true(s.P[0] == (LQG_T)1.1875 && s.P[1] == (LQG_T)0.5 && s.P[2] == (LQG_T)0.5
                    && s.P[3] == (LQG_T)1.125);
        t = SFX(noisy)(TVLQG_LQG_CONTROL_FIRST);
        t.gate = (g == 1) ? SFX(gate2_5) : NULL;
        assert_int_equal(SFX(init)(&s, &t), TVLQG_OK);
        assert_int_equal(SFX(tvlqg_lqg_step)(&s.core, y, 3U, u, &info), TVLQG_OK);
        assert_int_equal(info, 0U);
        assert_true(u[0] == (LQG_T)-3 && s.xhat[0] == (LQG_T)3.5 && s.xhat[1] == (LQG_T)-1);
        assert_true(s.P[0] == (LQG_T)0.625 && s.P[1] == (LQG_T)0.5 && s.P[2] == (LQG_T)0.5
                    && s.P[3] == (LQG_T)1.125);
    }
    t = SFX(noisy)(TVLQG_LQG_MEASURE_FIRST); /* without the sensor's term the gate drops it */
    t.gate = SFX(gate2_5);
    t.Cbar = NULL;
    t.g_var = NULL;
    assert_int_equal(SFX(init)(&s, &t), TVLQG_OK);
    assert_int_equal(SFX(tvlqg_lqg_step)(&s.core, y, 3U, u, &info), TVLQG_OK);
    assert_int_equal(info, TVLQG_LQG_INFO_OUTLIER | TVLQG_LQG_INFO_MISSED);
    for (c = 0; c < 8; ++c) { /* inconsistent noise tables */
        t = SFX(noisy)(TVLQG_LQG_CONTROL_FIRST);
        switch (c) {
        case 0: t.phi2 = NULL; break;                                   /* Abar without phi2 */
        case 1: t.Bbar = NULL; break;                                   /* delays without Bbar */
        case 2: t.Abar = NULL; t.phi2 = NULL; t.Bbar = NULL; break;     /* rho alone */
        case 3: t.g_var = NULL; break;                                  /* Cbar without g_var */
        case 4: t.g_var = SFX(g_var_bad); break;                        /* g_var < 0 */
        case 5: t.information = TVLQG_LQG_MEASURE_FIRST; break;         /* wv_cov, measure first */
        case 6: t.phi2 = SFX(phi2_bad); break;                          /* phi2 < 0 */
        default: t.mode = TVLQG_LQG_PRECOMPUTED; t.K_off = K_off; t.K = SFX(K); break;
        }
        memset(&s, 0xA5, sizeof s);
        assert_int_equal(SFX(init)(&s, &t), TVLQG_ERR_CONFIG);
        assert_int_equal(s.core.magic, 0U);
    }
}

/* Periodic tables (API 5): the three steps are one period looped for ever; the phase wraps
   while k saturates (an instance with k = UINT32_MAX - 1 steps bit for bit as one with a small
   k at the same phase), a reset takes the P0 of its phase, a phase out of range is corrupt. */
static void SFX(test_periodic)(void **state)
{
    static const LQG_T P0_per[12] = {1, 0, 0, 1, 2, 0, 0, 2, 0.5, 0, 0, 0.5};
    LQG_T P0_bad[12];
    uint32_t mode, k, i;
    (void)state;
    for (mode = TVLQG_LQG_PRECOMPUTED; mode <= TVLQG_LQG_RUNTIME; ++mode) {
        TABLES t = SFX(tables)(mode);
        SFX(inst) a, b;
        LQG_T y[2] = {0.5, -0.25}, ua[1], ub[1];
        uint32_t ia, ib;
        t.past_horizon = TVLQG_LQG_PAST_PERIODIC;
        if (mode == TVLQG_LQG_RUNTIME) {
            t.P0 = P0_per;
        }
        assert_int_equal(SFX(init)(&a, &t), TVLQG_OK);
        assert_int_equal(a.core.phase, 0U);
        for (k = 0U; k < 10U; ++k) { /* never past the horizon */
            assert_int_equal(SFX(tvlqg_lqg_sensors_next)(&a.core), sched_bits[k % 3U]);
            assert_int_equal(SFX(tvlqg_lqg_step)(&a.core, y, 3U, ua, &ia), TVLQG_OK);
            assert_int_equal(ia & TVLQG_LQG_INFO_HOLD, 0U);
            assert_int_equal(a.core.phase, (k + 1U) % 3U);
            assert_int_equal(SFX(tvlqg_lqg_step_index)(&a.core), k + 1U);
        }
        /* the same phase, k next to 2^32: the same words */
        assert_int_equal(SFX(init)(&a, &t), TVLQG_OK);
        assert_int_equal(SFX(init)(&b, &t), TVLQG_OK);
        for (k = 0U; k < 2U; ++k) {
            assert_int_equal(SFX(tvlqg_lqg_step)(&a.core, y, 3U, ua, &ia), TVLQG_OK);
            assert_int_equal(SFX(tvlqg_lqg_step)(&b.core, y, 3U, ub, &ib), TVLQG_OK);
        }
        assert_int_equal(b.core.phase, 2U); /* P - 1: it wraps at the next step */
        b.core.k = UINT32_MAX - 1U;
        for (k = 0U; k < 7U; ++k) {
            y[0] = (LQG_T)0.125 * (LQG_T)k;
            assert_int_equal(SFX(tvlqg_lqg_sensors_next)(&a.core),
                             SFX(tvlqg_lqg_sensors_next)(&b.core));
            assert_int_equal(SFX(tvlqg_lqg_step)(&a.core, y, 3U, ua, &ia), TVLQG_OK);
            assert_int_equal(SFX(tvlqg_lqg_step)(&b.core, y, 3U, ub, &ib), TVLQG_OK);
            assert_int_equal(ia, ib);
            assert_memory_equal(ua, ub, sizeof ua);
            assert_memory_equal(a.xhat, b.xhat, sizeof a.xhat);
            if (mode == TVLQG_LQG_RUNTIME) {
                assert_memory_equal(a.P, b.P, sizeof a.P);
            }
            assert_int_equal(a.core.phase, b.core.phase);
            assert_int_equal(b.core.phase, (k + 3U) % 3U);
        }
        assert_int_equal(SFX(tvlqg_lqg_step_index)(&b.core), UINT32_MAX); /* saturated */
        assert_int_equal(SFX(tvlqg_lqg_step_index)(&a.core), 9U);
        /* applied after the wrap: B_0 of the last step's phase (every copy is the same) */
        assert_int_equal(SFX(tvlqg_lqg_applied)(&b.core, ub), TVLQG_OK);
        /* a phase out of range is corrupt: nothing changes */
        b.core.phase = 3U;
        assert_int_equal(SFX(tvlqg_lqg_step)(&b.core, y, 3U, ub, &ib), TVLQG_ERR_CORRUPT);
        assert_int_equal(SFX(tvlqg_lqg_sensors_next)(&b.core), 0U);
        assert_int_equal(SFX(tvlqg_lqg_step_index)(&b.core), 0U);
        assert_int_equal(b.core.phase, 3U);
        /* and a phase != 0 of tables that are not periodic */
        t.past_horizon = TVLQG_LQG_PAST_HOLD;
        t.P0 = SFX(P0);
        assert_int_equal(SFX(init)(&b, &t), TVLQG_OK);
        b.core.phase = 1U;
        assert_int_equal(SFX(tvlqg_lqg_step)(&b.core, y, 3U, ub, &ib), TVLQG_ERR_CORRUPT);
        t.past_horizon = 4U; /* no such policy */
        assert_int_equal(SFX(init)(&b, &t), TVLQG_ERR_CONFIG);
        t.past_horizon = TVLQG_LQG_PAST_STATIONARY; /* without its tables */
        assert_int_equal(SFX(init)(&b, &t), TVLQG_ERR_CONFIG);
    }
    { /* runtime: a NaN in RAM at phase 2 (no sensor on) restarts from x0, P0[2] */
        TABLES t = SFX(tables)(TVLQG_LQG_RUNTIME);
        SFX(inst) a;
        LQG_T y[2] = {0, 0}, u[1];
        uint32_t info;
        t.past_horizon = TVLQG_LQG_PAST_PERIODIC;
        t.P0 = P0_per;
        assert_int_equal(SFX(init)(&a, &t), TVLQG_OK);
        assert_true(a.P[0] == (LQG_T)1 && a.P[3] == (LQG_T)1); /* P0[0] */
        assert_int_equal(SFX(tvlqg_lqg_step)(&a.core, y, 0U, u, &info), TVLQG_OK);
        assert_int_equal(SFX(tvlqg_lqg_step)(&a.core, y, 0U, u, &info), TVLQG_OK);
        a.xhat[0] = SFX(nan)();
        assert_int_equal(SFX(tvlqg_lqg_step)(&a.core, y, 0U, u, &info), TVLQG_OK);
        assert_true((info & TVLQG_LQG_INFO_RESET) != 0U);
        /* P' = A P0[2] A' + W = [[0.75, 0.25], [0.25, 0.625]] (exact) */
        assert_true(a.P[0] == (LQG_T)0.75 && a.P[1] == (LQG_T)0.25 && a.P[2] == (LQG_T)0.25
                    && a.P[3] == (LQG_T)0.625);
        assert_int_equal(a.core.phase, 0U);
        /* P0 is checked for every phase */
        for (i = 0U; i < 12U; ++i) {
            P0_bad[i] = P0_per[i];
        }
        P0_bad[9] = SFX(nan)();
        t.P0 = P0_bad;
        assert_int_equal(SFX(init)(&a, &t), TVLQG_ERR_CONFIG);
    }
}

static const LQG_T SFX(P0_per3)[12] = {1, 0, 0, 1, 1, 0, 0, 1, 1, 0, 0, 1};

/* Finite tables with TVLQG_LQG_PAST_STATIONARY (API 5): the step that takes k to steps hands the
   instance over to the periodic tables of `stationary` (phase 0), never past the horizon; init
   starts again from the finite tables; tables that do not fit one instance are refused. */
static void SFX(test_stationary_handover)(void **state)
{
    uint32_t mode, k;
    (void)state;
    for (mode = TVLQG_LQG_PRECOMPUTED; mode <= TVLQG_LQG_RUNTIME; ++mode) {
        TABLES t = SFX(tables)(mode), per = SFX(tables)(mode), bad;
        SFX(inst) a;
        LQG_T y[2] = {0.5, -0.25}, u[1];
        uint32_t info;
        per.past_horizon = TVLQG_LQG_PAST_PERIODIC;
        if (mode == TVLQG_LQG_RUNTIME) {
            per.P0 = SFX(P0_per3); /* one per phase */
        }
        t.past_horizon = TVLQG_LQG_PAST_STATIONARY;
        t.stationary = &per;
        assert_int_equal(SFX(init)(&a, &t), TVLQG_OK);
        for (k = 0U; k < 9U; ++k) {
            assert_true(a.core.tab == ((k < 3U) ? &t : &per));
            assert_int_equal(SFX(tvlqg_lqg_sensors_next)(&a.core), sched_bits[k % 3U]);
            assert_int_equal(SFX(tvlqg_lqg_step)(&a.core, y, 3U, u, &info), TVLQG_OK);
            assert_int_equal(info & TVLQG_LQG_INFO_HOLD, 0U);
            assert_int_equal(SFX(tvlqg_lqg_step_index)(&a.core), k + 1U);
        }
        assert_true(a.core.tab == &per && a.core.phase == 0U);
        assert_int_equal(SFX(tvlqg_lqg_applied)(&a.core, u), TVLQG_OK);
        assert_int_equal(SFX(init)(&a, &t), TVLQG_OK);
        assert_true(a.core.tab == &t && a.core.phase == 0U);
        bad = per;
        bad.n = 3U; /* another size */
        t.stationary = &bad;
        assert_int_equal(SFX(init)(&a, &t), TVLQG_ERR_CONFIG);
        bad = per;
        bad.past_horizon = TVLQG_LQG_PAST_ERROR; /* not periodic */
        assert_int_equal(SFX(init)(&a, &t), TVLQG_ERR_CONFIG);
        bad = per;
        bad.mode = 1U - mode; /* another estimator */
        assert_int_equal(SFX(init)(&a, &t), TVLQG_ERR_CONFIG);
        t.stationary = NULL; /* the policy without its tables */
        assert_int_equal(SFX(init)(&a, &t), TVLQG_ERR_CONFIG);
        t.past_horizon = TVLQG_LQG_PAST_HOLD; /* tables for another policy */
        t.stationary = &per;
        assert_int_equal(SFX(init)(&a, &t), TVLQG_ERR_CONFIG);
    }
}

#endif
