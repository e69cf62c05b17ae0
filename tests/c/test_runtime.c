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
    tvlqg_gains_f64 g = {1, 1, 5, 1, TVLQG_PAST_HOLD, TVLQG_ON_ERROR_ZERO, 0U, Kx, Ku, k_off, NULL, NULL, NULL, u_past, NULL, NULL};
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
    tvlqg_gains_f32 g = {2, 1, 1, 1, TVLQG_PAST_HOLD, TVLQG_ON_ERROR_ZERO, 0U, Kx, Ku, k_off, NULL, NULL, NULL, u_past, NULL, NULL};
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
    tvlqg_ctrl_f64 c;
    int rep;
    (void)state;
    fill64(&f, 2, 2, 2, 3, TVLQG_PAST_ERROR, 5);
    assert_int_equal(tvlqg_ctrl_init_f64(&c, &f.g, ring, f.u_past), TVLQG_OK);
    for (rep = 0; rep < 3; ++rep) assert_int_equal(tvlqg_ctrl_step_f64(&c, x, u), TVLQG_OK);
    for (rep = 0; rep < 2; ++rep) {
        uint32_t head = c.head;
        u[0] = u[1] = 7.0;
        assert_int_equal(tvlqg_ctrl_step_f64(&c, x, u), TVLQG_ERR_PAST_HORIZON);
        assert_true(u[0] == 0.0 && u[1] == 0.0);      /* the zero fallback, */
        assert_true(ring[head * 2] == 0.0 && ring[head * 2 + 1] == 0.0); /* recorded, */
        assert_int_equal(c.head, (head + 1U) % 2U);   /* and time moves on */
    }
    assert_int_equal(c.k, 5);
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
    tvlqg_ctrl_f64 c;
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
    assert_int_equal(tvlqg_ctrl_step_f64(NULL, x, u), TVLQG_ERR_NULL);
    assert_int_equal(tvlqg_ctrl_step_index_f64(NULL), 0);
    u[0] = u[1] = 3.0;
    /* a NULL x or u_out is a failed step: the zero fallback is recorded and k advances */
    assert_int_equal(tvlqg_ctrl_step_f64(&c, NULL, u), TVLQG_ERR_NULL);
    assert_true(u[0] == 0.0 && u[1] == 0.0);
    assert_int_equal(tvlqg_ctrl_step_index_f64(&c), 1);
    assert_int_equal(tvlqg_ctrl_step_f64(&c, x, NULL), TVLQG_ERR_NULL);
    assert_int_equal(tvlqg_ctrl_step_index_f64(&c), 2);
    assert_true(ring[0] == 0.0 && ring[1] == 0.0 && ring[2] == 0.0 && ring[3] == 0.0);
    assert_int_equal(tvlqg_ctrl_applied_f64(&c, NULL), TVLQG_ERR_NULL);
    assert_int_equal(tvlqg_ctrl_applied_f64(NULL, u), TVLQG_ERR_NULL);
    assert_int_equal(tvlqg_ctrl_track_f64(NULL, x, u), TVLQG_ERR_NULL);

    memset(&cz, 0, sizeof cz); /* a zeroed static instance that was never initialised */
    assert_int_equal(tvlqg_ctrl_step_f32(&cz, &xf, &uf), TVLQG_ERR_NOT_INITIALIZED);
    assert_true(uf == 5.0f); /* m unknown: u_out untouched */
    assert_int_equal(tvlqg_ctrl_step_index_f32(&cz), 0);
}

static void check_nonfinite_x(double bad)
{
    static fixture64 f;
    double ring[4], x[2], u[2];
    tvlqg_ctrl_f64 c;
    fill64(&f, 2, 2, 2, 3, TVLQG_PAST_ERROR, 11);
    assert_int_equal(tvlqg_ctrl_init_f64(&c, &f.g, ring, f.u_past), TVLQG_OK);
    x[0] = 0.5; x[1] = 0.5;
    assert_int_equal(tvlqg_ctrl_step_f64(&c, x, u), TVLQG_OK);
    x[1] = bad;
    u[0] = u[1] = 9.0;
    assert_int_equal(tvlqg_ctrl_step_f64(&c, x, u), TVLQG_ERR_NONFINITE_ARG);
    assert_true(u[0] == 0.0 && u[1] == 0.0);
    assert_int_equal(c.k, 2);                         /* the bad sample took its step, */
    assert_true(ring[2] == 0.0 && ring[3] == 0.0);    /* and its input 0 is u_1 */
    x[1] = 0.5;
    assert_int_equal(tvlqg_ctrl_step_f64(&c, x, u), TVLQG_OK);
    assert_int_equal(c.k, 3);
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
    static const float Kx[2] = {1.0f, 1.0f};
    static const float k_off[2] = {0.0f, 0.0f};
    /* two steps: the NaN step takes the first (time never slips) */
    tvlqg_gains_f32 g = {1, 1, 0, 2, TVLQG_PAST_ERROR, TVLQG_ON_ERROR_ZERO, 0U, Kx, NULL, k_off, NULL, NULL, NULL, NULL, NULL, NULL};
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
    tvlqg_gains_f64 g = {2, 1, 0, 2, TVLQG_PAST_ERROR, TVLQG_ON_ERROR_ZERO, 0U, Kx, NULL, k_off, NULL, NULL, NULL, NULL, NULL, NULL};
    tvlqg_ctrl_f64 c;
    double x[2] = {1.0, 1.0}, u = 4.0;
    (void)state;
    assert_int_equal(tvlqg_ctrl_init_f64(&c, &g, NULL, NULL), TVLQG_OK);
    assert_int_equal(tvlqg_ctrl_step_f64(&c, x, &u), TVLQG_ERR_NONFINITE_RESULT);
    assert_true(u == 0.0);
    assert_int_equal(c.k, 1);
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
    {
        static const double lo[2] = {-1.0, 1.0}, hi[2] = {1.0, 1.0}; /* entry 1: lo == hi */
        volatile double zero = 0.0;
        double nan_hi[2];
        g = f.g; g.on_error = 3U;
        assert_int_equal(tvlqg_ctrl_init_f64(&c, &g, ring, f.u_past), TVLQG_ERR_CONFIG);
        g = f.g; g.u_min = lo; g.u_max = hi;
        assert_int_equal(tvlqg_ctrl_init_f64(&c, &g, ring, f.u_past), TVLQG_ERR_CONFIG);
        nan_hi[0] = zero / zero; nan_hi[1] = 2.0;
        g = f.g; g.u_max = nan_hi; /* a NaN bound */
        assert_int_equal(tvlqg_ctrl_init_f64(&c, &g, ring, f.u_past), TVLQG_ERR_CONFIG);
        assert_int_equal(c.magic, 0);
        g = f.g; g.d = 0; g.Ku = NULL; g.u_past = NULL; g.on_error = TVLQG_ON_ERROR_HOLD;
        assert_int_equal(tvlqg_ctrl_init_f64(&c, &g, NULL, NULL), TVLQG_ERR_NULL); /* its row */
    }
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
    assert_string_equal(tvlqg_status_name(TVLQG_ERR_MASK), "mask names a sensor that does not exist");
    assert_string_equal(tvlqg_status_name(TVLQG_ERR_CORRUPT), "memory corruption detected");
    assert_string_equal(tvlqg_status_name(TVLQG_ERR_LIMITS), "input outside the actuator limits");
    assert_string_equal(tvlqg_status_name((tvlqg_status)99), "unknown status");
}

/* u_k = -(x + u_{k-2}) (n = m = 1, d = 2) clamped to [-1, 2]: clamp, then push; the hold
   fallback repeats the last applied input; applied replaces it; track pushes a given input */
static tvlqg_gains_f64 clamp_gains(uint32_t on_error)
{
    static const double Kx[1] = {1.0}, Ku[2] = {1.0, 0.0}, k_off[1] = {0.0};
    static const double u_past[2] = {0.5, -0.25}, lo[1] = {-1.0}, hi[1] = {2.0};
    tvlqg_gains_f64 g = {1, 1, 2, 1, TVLQG_PAST_HOLD, TVLQG_ON_ERROR_ZERO, 0U, Kx, Ku, k_off,
                         NULL, NULL, NULL, u_past, lo, hi};
    g.on_error = on_error;
    return g;
}

static void test_clamp_then_push(void **state)
{
    tvlqg_gains_f64 g = clamp_gains(TVLQG_ON_ERROR_ZERO);
    tvlqg_ctrl_f64 c;
    double ring[2], x, u;
    (void)state;
    assert_int_equal(tvlqg_ctrl_init_f64(&c, &g, ring, g.u_past), TVLQG_OK);
    x = 3.0;  /* u_0 = -(3 + 0.5) = -3.5 -> -1 */
    assert_int_equal(tvlqg_ctrl_step_f64(&c, &x, &u), TVLQG_OK);
    assert_true(u == -1.0 && ring[0] == -1.0);
    x = -4.0; /* u_1 = -(-4 - 0.25) = 4.25 -> 2 */
    assert_int_equal(tvlqg_ctrl_step_f64(&c, &x, &u), TVLQG_OK);
    assert_true(u == 2.0 && ring[1] == 2.0);
    x = 0.5;  /* u_2 = -(0.5 + u_0) = -(0.5 - 1) = 0.5: the clamped u_0 was recorded */
    assert_int_equal(tvlqg_ctrl_step_f64(&c, &x, &u), TVLQG_OK);
    assert_true(u == 0.5);
}

static void test_hold_applied_track(void **state)
{
    tvlqg_gains_f64 g = clamp_gains(TVLQG_ON_ERROR_HOLD);
    tvlqg_ctrl_f64 c;
    volatile double zero = 0.0;
    double ring[2], x, u, v;
    (void)state;
    assert_int_equal(tvlqg_ctrl_init_f64(&c, &g, ring, g.u_past), TVLQG_OK);
    x = zero / zero; /* hold: the last applied input is u_{-1} = -0.25 */
    assert_int_equal(tvlqg_ctrl_step_f64(&c, &x, &u), TVLQG_ERR_NONFINITE_ARG);
    assert_true(u == -0.25 && ring[0] == -0.25 && c.k == 1 && c.head == 1);
    v = 1.5; /* the actuator applied 1.5 instead */
    assert_int_equal(tvlqg_ctrl_applied_f64(&c, &v), TVLQG_OK);
    assert_true(ring[0] == 1.5 && c.k == 1);
    v = 1.0 / zero;
    assert_int_equal(tvlqg_ctrl_applied_f64(&c, &v), TVLQG_ERR_NONFINITE_ARG);
    assert_true(ring[0] == 1.5);
    x = 1.0 / zero; /* hold the applied 1.5 */
    assert_int_equal(tvlqg_ctrl_step_f64(&c, &x, &u), TVLQG_ERR_NONFINITE_ARG);
    assert_true(u == 1.5 && ring[1] == 1.5 && c.k == 2);
    v = 5.0; /* manual mode: 5 reached the plant (outside the limits: recorded as given) */
    assert_int_equal(tvlqg_ctrl_track_f64(&c, NULL, &v), TVLQG_OK);
    assert_true(ring[0] == 5.0 && c.k == 3 && c.head == 1);
    v = zero / zero; /* unknown input: the fallback, the last input 5 clamped to 2 */
    assert_int_equal(tvlqg_ctrl_track_f64(&c, NULL, &v), TVLQG_ERR_NONFINITE_ARG);
    assert_true(ring[1] == 2.0 && c.k == 4);
    assert_int_equal(tvlqg_ctrl_track_f64(&c, NULL, NULL), TVLQG_ERR_NULL);
    assert_true(ring[0] == 2.0 && c.k == 5 && tvlqg_ctrl_step_index_f64(&c) == 5);
    x = 0.25; /* u_5 = -(0.25 + u_3) = -2.25 -> -1 */
    assert_int_equal(tvlqg_ctrl_step_f64(&c, &x, &u), TVLQG_OK);
    assert_true(u == -1.0);
}

static void test_init_validates_u_past(void **state)
{
    tvlqg_gains_f64 g = clamp_gains(TVLQG_ON_ERROR_ZERO);
    tvlqg_ctrl_f64 c;
    volatile double zero = 0.0;
    double ring[2], past[2] = {0.0, 2.5}, x = 0.0, u = 4.0;
    (void)state;
    assert_int_equal(tvlqg_ctrl_init_f64(&c, &g, ring, past), TVLQG_ERR_LIMITS);
    assert_int_equal(tvlqg_ctrl_step_f64(&c, &x, &u), TVLQG_ERR_NOT_INITIALIZED);
    assert_true(u == 4.0);
    past[1] = zero / zero;
    assert_int_equal(tvlqg_ctrl_init_f64(&c, &g, ring, past), TVLQG_ERR_NONFINITE_ARG);
    past[1] = 2.0; /* on the limit: fine */
    assert_int_equal(tvlqg_ctrl_init_f64(&c, &g, ring, past), TVLQG_OK);
}

static void test_magic_and_head_checks(void **state)
{
    tvlqg_gains_f64 g = clamp_gains(TVLQG_ON_ERROR_HOLD);
    tvlqg_ctrl_f64 c;
    double ring[2], x = 0.25, u = 9.0;
    (void)state;
    memset(&c, 0xA5, sizeof c); /* garbage that was never initialised */
    assert_int_equal(tvlqg_ctrl_step_f64(&c, &x, &u), TVLQG_ERR_NOT_INITIALIZED);
    assert_true(u == 9.0);
    assert_int_equal(tvlqg_ctrl_init_f64(&c, &g, ring, g.u_past), TVLQG_OK);
    assert_int_equal(c.magic, TVLQG_CTRL_MAGIC);
    c.head = 2U; /* d = 2: out of range */
    assert_int_equal(tvlqg_ctrl_step_f64(&c, &x, &u), TVLQG_ERR_CORRUPT);
    assert_true(u == 0.0 && c.k == 0); /* zero (within [-1, 2]), not advanced */
    assert_int_equal(tvlqg_ctrl_applied_f64(&c, &x), TVLQG_ERR_CORRUPT);
    assert_int_equal(tvlqg_ctrl_track_f64(&c, &x, &x), TVLQG_ERR_CORRUPT);
    c.head = 0U;
    c.u_hist = NULL;
    assert_int_equal(tvlqg_ctrl_step_f64(&c, &x, &u), TVLQG_ERR_CORRUPT);
}

/* the runtime's ROM self-test: the CRC of the tables in field order against tables_crc32 */
static void test_tables_check(void **state)
{
    tvlqg_gains_f64 g = clamp_gains(TVLQG_ON_ERROR_ZERO);
    uint32_t crc = 0U;
    (void)state;
    crc = tvlqg_crc32(crc, g.Kx, 1U * sizeof(double));
    crc = tvlqg_crc32(crc, g.Ku, 2U * sizeof(double));
    crc = tvlqg_crc32(crc, g.k_off, 1U * sizeof(double));
    crc = tvlqg_crc32(crc, g.u_past, 2U * sizeof(double));
    crc = tvlqg_crc32(crc, g.u_min, sizeof(double));
    crc = tvlqg_crc32(crc, g.u_max, sizeof(double));
    assert_int_equal(tvlqg_ctrl_tables_check_f64(&g), TVLQG_ERR_CORRUPT); /* crc word 0 */
    g.tables_crc32 = crc;
    assert_int_equal(tvlqg_ctrl_tables_check_f64(&g), TVLQG_OK);
    g.tables_crc32 = crc ^ 1U;
    assert_int_equal(tvlqg_ctrl_tables_check_f64(&g), TVLQG_ERR_CORRUPT);
    g.tables_crc32 = crc;
    g.u_max = NULL; /* one table fewer: another CRC */
    assert_int_equal(tvlqg_ctrl_tables_check_f64(&g), TVLQG_ERR_CORRUPT);
    g.m = 0U;
    assert_int_equal(tvlqg_ctrl_tables_check_f64(&g), TVLQG_ERR_CONFIG);
    assert_int_equal(tvlqg_ctrl_tables_check_f64(NULL), TVLQG_ERR_NULL);
}

/* select: the ring, head and k carry over, the next steps are the new tables' law on the inputs
   already pushed (the naive reference keeps its history and switches its gains); refusals
   leave the instance as it was */
static void test_select(void **state)
{
    static fixture64 fa, fb, fc;
    static double ring[MAXD * MAXM];
    tvlqg_ctrl_f64 c, saved;
    naive64 r;
    double x[MAXN], u[MAXM], ur[MAXM];
    uint32_t k, i, s = 5U, n = 2U, m = 2U, d = 3U, steps = 12U;
    int differs = 0;
    (void)state;
    fill64(&fa, n, m, d, steps, TVLQG_PAST_HOLD, 1U);
    fill64(&fb, n, m, d, steps, TVLQG_PAST_HOLD, 2U);
    assert_int_equal(tvlqg_ctrl_init_f64(&c, &fa.g, ring, fa.u_past), TVLQG_OK);
    memset(&r, 0, sizeof r);
    memcpy(r.hist, fa.u_past, (size_t)d * m * sizeof(double));
    for (k = 0; k < steps + 2U; ++k) {
        const fixture64 *f = (k < 4U || k >= 9U) ? &fa : &fb; /* switch at 4 (ring full) and 9 */
        if (k == 4U || k == 9U) {
            assert_int_equal(tvlqg_ctrl_select_f64(&c, &f->g), TVLQG_OK);
            assert_int_equal(c.k, k); /* time carries over */
        }
        for (i = 0; i < n; ++i) x[i] = dyadic(&s);
        assert_int_equal(tvlqg_ctrl_step_f64(&c, x, u), TVLQG_OK);
        if (f == &fb) { /* the old tables' step differs: the switch matters */
            naive64 other = r;
            double ua[MAXM];
            naive_step(&fa, &other, x, ua);
            differs = differs || ua[0] != u[0] || ua[1] != u[1];
        }
        naive_step(f, &r, x, ur);
        for (i = 0; i < m; ++i) assert_true(u[i] == ur[i]);
    }
    assert_true(differs);
    /* refusals, in order, with the instance unchanged */
    saved = c;
    assert_int_equal(tvlqg_ctrl_select_f64(NULL, &fb.g), TVLQG_ERR_NULL);
    assert_int_equal(tvlqg_ctrl_select_f64(&c, NULL), TVLQG_ERR_NULL);
    fill64(&fc, n, m, d + 1U, steps, TVLQG_PAST_HOLD, 3U); /* another d */
    assert_int_equal(tvlqg_ctrl_select_f64(&c, &fc.g), TVLQG_ERR_CONFIG);
    fill64(&fc, n, m, d, steps - 1U, TVLQG_PAST_HOLD, 3U); /* another horizon */
    assert_int_equal(tvlqg_ctrl_select_f64(&c, &fc.g), TVLQG_ERR_CONFIG);
    fill64(&fc, n, m, d, steps, TVLQG_PAST_ERROR, 3U); /* another policy */
    assert_int_equal(tvlqg_ctrl_select_f64(&c, &fc.g), TVLQG_ERR_CONFIG);
    fill64(&fc, n, m, d, steps, TVLQG_PAST_HOLD, 3U);
    fc.g.on_error = TVLQG_ON_ERROR_HOLD; /* another fallback */
    assert_int_equal(tvlqg_ctrl_select_f64(&c, &fc.g), TVLQG_ERR_CONFIG);
    fc.g.on_error = TVLQG_ON_ERROR_ZERO;
    fc.g.Kx = NULL; /* invalid tables */
    assert_int_equal(tvlqg_ctrl_select_f64(&c, &fc.g), TVLQG_ERR_CONFIG);
    assert_true(c.gains == saved.gains && c.u_hist == saved.u_hist && c.head == saved.head
                && c.k == saved.k && c.magic == saved.magic);
    c.head = d; /* corrupted */
    assert_int_equal(tvlqg_ctrl_select_f64(&c, &fb.g), TVLQG_ERR_CORRUPT);
    assert_true(c.gains == &fa.g);
    memset(&c, 0xA5, sizeof c); /* never initialised */
    assert_int_equal(tvlqg_ctrl_select_f64(&c, &fb.g), TVLQG_ERR_NOT_INITIALIZED);
    memset(&c, 0, sizeof c);
    assert_int_equal(tvlqg_ctrl_select_f64(&c, &fb.g), TVLQG_ERR_NOT_INITIALIZED);
}

/* the float build of select: the same checks on a one-state controller */
static void test_select_float(void **state)
{
    static const float kx_a[2] = {1.0f, 1.0f}, kx_b[2] = {2.0f, 2.0f}, ko[2] = {0.0f, 0.0f};
    static const float ku[2] = {0.5f, 0.5f}, up[1] = {1.0f};
    tvlqg_gains_f32 a, b;
    tvlqg_ctrl_f32 c;
    float ring[1], x = 1.0f, u;
    (void)state;
    memset(&a, 0, sizeof a);
    a.n = 1U; a.m = 1U; a.d = 1U; a.steps = 2U; a.past_horizon = TVLQG_PAST_HOLD;
    a.Kx = kx_a; a.Ku = ku; a.k_off = ko; a.u_past = up;
    b = a;
    b.Kx = kx_b;
    assert_int_equal(tvlqg_ctrl_select_f32(NULL, &b), TVLQG_ERR_NULL);
    memset(&c, 0xA5, sizeof c);
    assert_int_equal(tvlqg_ctrl_select_f32(&c, &b), TVLQG_ERR_NOT_INITIALIZED);
    assert_int_equal(tvlqg_ctrl_init_f32(&c, &a, ring, up), TVLQG_OK);
    assert_int_equal(tvlqg_ctrl_step_f32(&c, &x, &u), TVLQG_OK);
    assert_true(u == -1.5f); /* -(1*1 + 0.5*1) */
    assert_int_equal(tvlqg_ctrl_select_f32(&c, &b), TVLQG_OK);
    assert_int_equal(tvlqg_ctrl_step_f32(&c, &x, &u), TVLQG_OK);
    assert_true(u == -1.25f); /* -(2*1 + 0.5*(-1.5)): the ring holds the old member's input */
    assert_int_equal(c.k, 2U);
    a.d = 2U; /* (b is the active tables now) */
    assert_int_equal(tvlqg_ctrl_select_f32(&c, &a), TVLQG_ERR_CONFIG);
    assert_int_equal(tvlqg_ctrl_select_f32(&c, NULL), TVLQG_ERR_NULL);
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
        cmocka_unit_test(test_clamp_then_push),
        cmocka_unit_test(test_hold_applied_track),
        cmocka_unit_test(test_init_validates_u_past),
        cmocka_unit_test(test_magic_and_head_checks),
        cmocka_unit_test(test_tables_check),
        cmocka_unit_test(test_select),
        cmocka_unit_test(test_select_float),
    };
    return cmocka_run_group_tests_name("tvlqg runtime", tests, NULL, NULL);
}
