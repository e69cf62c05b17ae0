/* cmocka unit tests of the tvlqg runtime (runtime_c/): ring buffer, delays, policies, bad input.
 *
 * Expected values come from an independent naive reference in this file (an explicit history
 * array shifted with memmove every step, gains indexed by nested loops, no ring) or are worked
 * out by hand in comments. The reference sums in the documented order (docs/c_runtime.md:
 * Kx terms, then Ku terms oldest first, then k_off), so results agree exactly while the ring
 * indexing, gain selection and policies are checked independently.
 */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <string.h>
#include <float.h>
#include <cmocka.h>

#include "tvlqg_ctrl.h"

#define MAXN 4
#define MAXM 3
#define MAXD 40
#define MAXT 64

typedef struct {
    tvlqg_gains_f64 g;
    double Kx[MAXT * MAXM * MAXN];
    double Ku[MAXT * MAXD * MAXM * MAXM];
    double k_off[MAXT * MAXM];
    double Kx_inf[MAXM * MAXN];
    double Ku_inf[MAXD * MAXM * MAXM];
    double k_off_inf[MAXM];
    double u_past[MAXD * MAXM];
} fixture64;

/* Deterministic dyadic pseudo-random values in {-1, -0.75, ..., 0.75}. */
static double dyadic(uint32_t *s)
{
    *s = *s * 1103515245U + 12345U;
    return (double)(int)((*s >> 16) % 8U) * 0.25 - 1.0;
}

static void fill64(fixture64 *f, uint32_t n, uint32_t m, uint32_t d, uint32_t steps,
                   uint32_t policy, uint32_t seed)
{
    uint32_t i, s = seed;
    memset(f, 0, sizeof *f);
    for (i = 0; i < steps * m * n; ++i) f->Kx[i] = dyadic(&s);
    /* Ku entries are scaled down so that inputs stay bounded and dyadic with few bits */
    for (i = 0; i < steps * d * m * m; ++i) f->Ku[i] = dyadic(&s) * 0.125;
    for (i = 0; i < steps * m; ++i) f->k_off[i] = dyadic(&s);
    for (i = 0; i < m * n; ++i) f->Kx_inf[i] = dyadic(&s);
    for (i = 0; i < d * m * m; ++i) f->Ku_inf[i] = dyadic(&s) * 0.125;
    for (i = 0; i < m; ++i) f->k_off_inf[i] = dyadic(&s);
    for (i = 0; i < d * m; ++i) f->u_past[i] = dyadic(&s);
    f->g.n = n; f->g.m = m; f->g.d = d; f->g.steps = steps; f->g.past_horizon = policy;
    f->g.Kx = steps ? f->Kx : NULL;
    f->g.Ku = (steps && d) ? f->Ku : NULL;
    f->g.k_off = steps ? f->k_off : NULL;
    if (policy == TVLQG_PAST_STATIONARY) {
        f->g.Kx_inf = f->Kx_inf;
        f->g.Ku_inf = d ? f->Ku_inf : NULL;
        f->g.k_off_inf = f->k_off_inf;
    }
    f->g.u_past = d ? f->u_past : NULL;
}

/* Naive reference: hist[j] = u_{k-d+j} (j = 0 oldest), shifted by one row each step. */
typedef struct {
    double hist[MAXD * MAXM];
    uint32_t k;
} naive64;

static void naive_step(const fixture64 *f, naive64 *r, const double *x, double *u)
{
    const tvlqg_gains_f64 *g = &f->g;
    const double *Kx, *Ku, *ko;
    uint32_t n = g->n, m = g->m, d = g->d, i, j, b, t;
    if (r->k < g->steps || g->past_horizon == TVLQG_PAST_HOLD) {
        t = r->k < g->steps ? r->k : g->steps - 1;
        Kx = f->Kx + t * m * n; Ku = f->Ku + t * d * m * m; ko = f->k_off + t * m;
    } else {
        Kx = f->Kx_inf; Ku = f->Ku_inf; ko = f->k_off_inf;
    }
    for (i = 0; i < m; ++i) {
        double s = 0.0;
        for (j = 0; j < n; ++j) s += Kx[i * n + j] * x[j];
        for (j = 0; j < d; ++j)
            for (b = 0; b < m; ++b) s += Ku[(j * m + i) * m + b] * r->hist[j * m + b];
        s += ko[i];
        u[i] = -s;
    }
    if (d) {
        memmove(r->hist, r->hist + m, (size_t)(d - 1) * m * sizeof(double));
        memcpy(r->hist + (size_t)(d - 1) * m, u, m * sizeof(double));
    }
    r->k++;
}

/* Run the runtime and the naive reference side by side for `steps_run` steps. */
static void run_against_naive(uint32_t n, uint32_t m, uint32_t d, uint32_t steps, uint32_t policy,
                              uint32_t steps_run, uint32_t seed)
{
    static fixture64 f;
    static double ring[MAXD * MAXM];
    tvlqg_ctrl_f64 c;
    naive64 r;
    double x[MAXN], u[MAXM], ur[MAXM];
    uint32_t k, i, s = seed * 7U + 1U;

    fill64(&f, n, m, d, steps, policy, seed);
    assert_int_equal(tvlqg_ctrl_init_f64(&c, &f.g, d ? ring : NULL, d ? f.u_past : NULL), TVLQG_OK);
    memset(&r, 0, sizeof r);
    memcpy(r.hist, f.u_past, (size_t)d * m * sizeof(double));
    for (k = 0; k < steps_run; ++k) {
        for (i = 0; i < n; ++i) x[i] = dyadic(&s);
        assert_int_equal(tvlqg_ctrl_step_f64(&c, x, u), TVLQG_OK);
        naive_step(&f, &r, x, ur);
        for (i = 0; i < m; ++i) assert_true(u[i] == ur[i]);
        assert_int_equal(c.k, k + 1U);
        if (d) assert_int_equal(c.head, (k + 1U) % d);
    }
}

static void test_delay_zero(void **state)
{
    (void)state;
    run_against_naive(3, 2, 0, 5, TVLQG_PAST_HOLD, 8, 1);
}

static void test_delay_one(void **state)
{
    (void)state;
    run_against_naive(2, 1, 1, 6, TVLQG_PAST_HOLD, 6, 2);
}

static void test_ring_wraparound(void **state)
{
    (void)state;
    /* d = 3, 20 steps: the ring head wraps six times */
    run_against_naive(2, 2, 3, 20, TVLQG_PAST_ERROR, 20, 3);
}

static void test_long_delay(void **state)
{
    (void)state;
    run_against_naive(1, 1, 40, 50, TVLQG_PAST_HOLD, 50, 4);
}

/* u_k = -(u_{k-d}) with d = 5, m = 1: u_past = 1..5 gives u_0..u_4 = -1..-5, u_5.. = 1..5. */
static void test_ring_order_by_hand(void **state)
{
    static const double Kx[1] = {0.0};
    static const double Ku[5] = {1.0, 0.0, 0.0, 0.0, 0.0}; /* j = 0 multiplies u_{k-5} */
    static const double k_off[1] = {0.0};
    static const double u_past[5] = {1.0, 2.0, 3.0, 4.0, 5.0};
    tvlqg_gains_f64 g = {1, 1, 5, 1, TVLQG_PAST_HOLD, Kx, Ku, k_off, NULL, NULL, NULL, u_past};
    double ring[5], x = 0.0, u;
    tvlqg_ctrl_f64 c;
    int k;
    (void)state;
    assert_int_equal(tvlqg_ctrl_init_f64(&c, &g, ring, u_past), TVLQG_OK);
    for (k = 0; k < 15; ++k) {
        double expect = ((k / 5) % 2 == 0 ? -1.0 : 1.0) * (double)(k % 5 + 1);
        assert_int_equal(tvlqg_ctrl_step_f64(&c, &x, &u), TVLQG_OK);
        assert_true(u == expect);
    }
}

static void test_float_build(void **state)
{
    /* n = 2, m = 1, d = 1: u_k = -(0.5 x0 - 0.25 x1 + 0.5 u_{k-1} + 1) */
    static const float Kx[2] = {0.5f, -0.25f};
    static const float Ku[1] = {0.5f};
    static const float k_off[1] = {1.0f};
    static const float u_past[1] = {2.0f};
    tvlqg_gains_f32 g = {2, 1, 1, 1, TVLQG_PAST_HOLD, Kx, Ku, k_off, NULL, NULL, NULL, u_past};
    tvlqg_ctrl_f32 c;
    float ring[1], x[2] = {4.0f, 8.0f}, u;
    (void)state;
    assert_int_equal(tvlqg_ctrl_init_f32(&c, &g, ring, u_past), TVLQG_OK);
    assert_int_equal(tvlqg_ctrl_step_f32(&c, x, &u), TVLQG_OK);
    assert_true(u == -2.0f); /* -(2 - 2 + 1 + 1) */
    assert_int_equal(tvlqg_ctrl_step_f32(&c, x, &u), TVLQG_OK);
    assert_true(u == 0.0f); /* -(2 - 2 - 1 + 1) */
}

static void test_past_horizon_error(void **state)
{
    static fixture64 f;
    double ring[2 * 2], x[2] = {0.5, -0.5}, u[2];
    tvlqg_ctrl_f64 c, before;
    int rep;
    (void)state;
    fill64(&f, 2, 2, 2, 3, TVLQG_PAST_ERROR, 5);
    assert_int_equal(tvlqg_ctrl_init_f64(&c, &f.g, ring, f.u_past), TVLQG_OK);
    for (rep = 0; rep < 3; ++rep) assert_int_equal(tvlqg_ctrl_step_f64(&c, x, u), TVLQG_OK);
    before = c;
    for (rep = 0; rep < 2; ++rep) {
        double ring_before[4];
        memcpy(ring_before, ring, sizeof ring);
        u[0] = u[1] = 7.0;
        assert_int_equal(tvlqg_ctrl_step_f64(&c, x, u), TVLQG_ERR_PAST_HORIZON);
        assert_true(u[0] == 0.0 && u[1] == 0.0);
        assert_memory_equal(&c, &before, sizeof c);
        assert_memory_equal(ring, ring_before, sizeof ring);
    }
    assert_int_equal(c.k, 3);
}

static void test_past_horizon_hold(void **state)
{
    (void)state;
    /* 4 stored steps, run 12: steps 4..11 must use the gains of step 3 (checked by the naive
       reference, which holds the last step too) */
    run_against_naive(2, 2, 3, 4, TVLQG_PAST_HOLD, 12, 6);
}

static void test_past_horizon_stationary(void **state)
{
    (void)state;
    run_against_naive(3, 2, 2, 4, TVLQG_PAST_STATIONARY, 12, 7);
}

static void test_stationary_only(void **state)
{
    (void)state;
    run_against_naive(2, 1, 2, 0, TVLQG_PAST_STATIONARY, 10, 8);
}

static void test_step_counter_saturates(void **state)
{
    static fixture64 f;
    double ring[2], x[1] = {0.25}, u[1];
    tvlqg_ctrl_f64 c;
    (void)state;
    fill64(&f, 1, 1, 2, 2, TVLQG_PAST_HOLD, 9);
    assert_int_equal(tvlqg_ctrl_init_f64(&c, &f.g, ring, f.u_past), TVLQG_OK);
    c.k = UINT32_MAX - 1U;
    assert_int_equal(tvlqg_ctrl_step_f64(&c, x, u), TVLQG_OK);
    assert_true(c.k == UINT32_MAX);
    assert_int_equal(tvlqg_ctrl_step_f64(&c, x, u), TVLQG_OK);
    assert_true(c.k == UINT32_MAX); /* no wrap back into the horizon */
}

static void test_null_pointers(void **state)
{
    static fixture64 f;
    double ring[4], x[2] = {1.0, 1.0}, u[2];
    tvlqg_ctrl_f64 c, before;
    tvlqg_ctrl_f32 cz;
    float xf = 1.0f, uf = 5.0f;
    (void)state;
    fill64(&f, 2, 2, 2, 3, TVLQG_PAST_ERROR, 10);
    assert_int_equal(tvlqg_ctrl_init_f64(NULL, &f.g, ring, f.u_past), TVLQG_ERR_NULL);
    assert_int_equal(tvlqg_ctrl_init_f64(&c, NULL, ring, f.u_past), TVLQG_ERR_NULL);
    assert_null(c.gains);
    assert_int_equal(tvlqg_ctrl_init_f64(&c, &f.g, NULL, f.u_past), TVLQG_ERR_NULL);
    assert_int_equal(tvlqg_ctrl_init_f64(&c, &f.g, ring, NULL), TVLQG_ERR_NULL);
    assert_int_equal(tvlqg_ctrl_step_f64(&c, x, u), TVLQG_ERR_NOT_INITIALIZED);

    assert_int_equal(tvlqg_ctrl_init_f64(&c, &f.g, ring, f.u_past), TVLQG_OK);
    before = c;
    assert_int_equal(tvlqg_ctrl_step_f64(NULL, x, u), TVLQG_ERR_NULL);
    u[0] = u[1] = 3.0;
    assert_int_equal(tvlqg_ctrl_step_f64(&c, NULL, u), TVLQG_ERR_NULL);
    assert_true(u[0] == 0.0 && u[1] == 0.0);
    assert_int_equal(tvlqg_ctrl_step_f64(&c, x, NULL), TVLQG_ERR_NULL);
    assert_memory_equal(&c, &before, sizeof c);
    assert_memory_equal(ring, f.u_past, sizeof ring);

    memset(&cz, 0, sizeof cz); /* a zeroed static instance that was never initialised */
    assert_int_equal(tvlqg_ctrl_step_f32(&cz, &xf, &uf), TVLQG_ERR_NOT_INITIALIZED);
    assert_true(uf == 5.0f); /* m unknown: u_out untouched */
}

static void check_nonfinite_x(double bad)
{
    static fixture64 f;
    double ring[4], ring_before[4], x[2], u[2];
    tvlqg_ctrl_f64 c, before;
    fill64(&f, 2, 2, 2, 3, TVLQG_PAST_ERROR, 11);
    assert_int_equal(tvlqg_ctrl_init_f64(&c, &f.g, ring, f.u_past), TVLQG_OK);
    x[0] = 0.5; x[1] = 0.5;
    assert_int_equal(tvlqg_ctrl_step_f64(&c, x, u), TVLQG_OK);
    before = c;
    memcpy(ring_before, ring, sizeof ring);
    x[1] = bad;
    u[0] = u[1] = 9.0;
    assert_int_equal(tvlqg_ctrl_step_f64(&c, x, u), TVLQG_ERR_NONFINITE_ARG);
    assert_true(u[0] == 0.0 && u[1] == 0.0);
    assert_memory_equal(&c, &before, sizeof c);
    assert_memory_equal(ring, ring_before, sizeof ring);
    x[1] = 0.5; /* a corrected sample continues as if the bad one never came */
    assert_int_equal(tvlqg_ctrl_step_f64(&c, x, u), TVLQG_OK);
    assert_int_equal(c.k, 2);
}

static void test_nonfinite_x(void **state)
{
    volatile double zero = 0.0;
    (void)state;
    check_nonfinite_x(zero / zero);   /* NaN */
    check_nonfinite_x(1.0 / zero);    /* +Inf */
    check_nonfinite_x(-1.0 / zero);   /* -Inf */
}

static void test_nonfinite_x_float(void **state)
{
    static const float Kx[1] = {1.0f};
    static const float k_off[1] = {0.0f};
    tvlqg_gains_f32 g = {1, 1, 0, 1, TVLQG_PAST_ERROR, Kx, NULL, k_off, NULL, NULL, NULL, NULL};
    tvlqg_ctrl_f32 c;
    volatile float zero = 0.0f;
    float x, u = 1.0f;
    (void)state;
    assert_int_equal(tvlqg_ctrl_init_f32(&c, &g, NULL, NULL), TVLQG_OK);
    x = zero / zero;
    assert_int_equal(tvlqg_ctrl_step_f32(&c, &x, &u), TVLQG_ERR_NONFINITE_ARG);
    assert_true(u == 0.0f);
    x = FLT_MAX;
    assert_int_equal(tvlqg_ctrl_step_f32(&c, &x, &u), TVLQG_OK); /* finite extreme is fine */
    assert_true(u == -FLT_MAX);
}

static void test_nonfinite_u_overflow(void **state)
{
    static const double Kx[2] = {DBL_MAX, DBL_MAX};
    static const double k_off[1] = {0.0};
    tvlqg_gains_f64 g = {2, 1, 0, 2, TVLQG_PAST_ERROR, Kx, NULL, k_off, NULL, NULL, NULL, NULL};
    tvlqg_ctrl_f64 c;
    double x[2] = {1.0, 1.0}, u = 4.0;
    (void)state;
    assert_int_equal(tvlqg_ctrl_init_f64(&c, &g, NULL, NULL), TVLQG_OK);
    assert_int_equal(tvlqg_ctrl_step_f64(&c, x, &u), TVLQG_ERR_NONFINITE_RESULT);
    assert_true(u == 0.0);
    assert_int_equal(c.k, 0);
}

static void test_init_config_errors(void **state)
{
    static fixture64 f;
    double ring[4];
    tvlqg_ctrl_f64 c;
    tvlqg_gains_f64 g;
    (void)state;
    fill64(&f, 2, 2, 2, 3, TVLQG_PAST_ERROR, 12);
    g = f.g; g.n = 0;
    assert_int_equal(tvlqg_ctrl_init_f64(&c, &g, ring, f.u_past), TVLQG_ERR_CONFIG);
    g = f.g; g.m = 0;
    assert_int_equal(tvlqg_ctrl_init_f64(&c, &g, ring, f.u_past), TVLQG_ERR_CONFIG);
    g = f.g; g.Kx = NULL;
    assert_int_equal(tvlqg_ctrl_init_f64(&c, &g, ring, f.u_past), TVLQG_ERR_CONFIG);
    g = f.g; g.Ku = NULL;
    assert_int_equal(tvlqg_ctrl_init_f64(&c, &g, ring, f.u_past), TVLQG_ERR_CONFIG);
    g = f.g; g.past_horizon = 7;
    assert_int_equal(tvlqg_ctrl_init_f64(&c, &g, ring, f.u_past), TVLQG_ERR_CONFIG);
    g = f.g; g.past_horizon = TVLQG_PAST_STATIONARY; /* no stationary tables */
    assert_int_equal(tvlqg_ctrl_init_f64(&c, &g, ring, f.u_past), TVLQG_ERR_CONFIG);
    g = f.g; g.steps = 0; g.past_horizon = TVLQG_PAST_HOLD; /* nothing to hold */
    assert_int_equal(tvlqg_ctrl_init_f64(&c, &g, ring, f.u_past), TVLQG_ERR_CONFIG);
    assert_null(c.gains);
}

static void test_status_names(void **state)
{
    (void)state;
    assert_string_equal(tvlqg_status_name(TVLQG_OK), "ok");
    assert_string_equal(tvlqg_status_name(TVLQG_ERR_NULL), "null pointer");
    assert_string_equal(tvlqg_status_name(TVLQG_ERR_NOT_INITIALIZED), "not initialized");
    assert_string_equal(tvlqg_status_name(TVLQG_ERR_CONFIG), "inconsistent tables");
    assert_string_equal(tvlqg_status_name(TVLQG_ERR_NONFINITE_ARG), "non-finite argument");
    assert_string_equal(tvlqg_status_name(TVLQG_ERR_NONFINITE_RESULT), "non-finite result");
    assert_string_equal(tvlqg_status_name(TVLQG_ERR_PAST_HORIZON), "past the horizon");
    assert_string_equal(tvlqg_status_name(TVLQG_ERR_SINGULAR), "singular innovation covariance");
    assert_string_equal(tvlqg_status_name(TVLQG_ERR_MISMATCH), "controller and estimator do not match");
    assert_string_equal(tvlqg_status_name(TVLQG_ERR_MASK), "mask names a sensor that does not exist");
    assert_string_equal(tvlqg_status_name((tvlqg_status)99), "unknown status");
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_delay_zero),
        cmocka_unit_test(test_delay_one),
        cmocka_unit_test(test_ring_wraparound),
        cmocka_unit_test(test_long_delay),
        cmocka_unit_test(test_ring_order_by_hand),
        cmocka_unit_test(test_float_build),
        cmocka_unit_test(test_past_horizon_error),
        cmocka_unit_test(test_past_horizon_hold),
        cmocka_unit_test(test_past_horizon_stationary),
        cmocka_unit_test(test_stationary_only),
        cmocka_unit_test(test_step_counter_saturates),
        cmocka_unit_test(test_null_pointers),
        cmocka_unit_test(test_nonfinite_x),
        cmocka_unit_test(test_nonfinite_x_float),
        cmocka_unit_test(test_nonfinite_u_overflow),
        cmocka_unit_test(test_init_config_errors),
        cmocka_unit_test(test_status_names),
    };
    return cmocka_run_group_tests_name("tvlqg runtime", tests, NULL, NULL);
}
