/* cmocka tests of the schedule runtime (runtime_c/tvlqg_sched.{h,c}): every
 * status, the no-change-on-error policy, the lean and exact handling of a missed reading.
 * Hand-built tables: n = 2, m = 1, two sensors of one row each, three steps. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include <cmocka.h>

#include "tvlqg_sched.h"

#define N 2U
#define M 1U
#define P 2U
#define STEPS 3U

static const double A[N * N] = {1.0, 0.5, 0.0, 0.9};
static const double B[N * M] = {0.0, 1.0};
static const double C[P * N] = {1.0, 0.0, 0.0, 1.0};
static const double Kc[STEPS * M * N] = {0.1, 0.2, 0.3, 0.4, 0.5, 0.6};
static const double Kf[STEPS * N * P] = {0.5, 0.0, 0.1, 0.0, /* t=0: sensor 0 */
                                          0.4, 0.2, 0.1, 0.3, /* t=1: both */
                                          0.0, 0.0, 0.0, 0.0}; /* t=2: none */
static const double MQM[N * N] = {0.1, 0.0, 0.0, 0.1};
static const double S[N * P] = {0.0, 0.0, 0.0, 0.0};
static const double R[P * P] = {0.5, 0.0, 0.0, 0.5};
static const double Q0[N * N] = {1.0, 0.0, 0.0, 1.0};
static const double m0[N] = {1.0, -1.0};
static const uint8_t sched[STEPS] = {1U, 3U, 0U};
static const uint8_t row_sensor[P] = {0U, 1U};

static tvlqg_sched_tables tables(uint32_t mode)
{
    tvlqg_sched_tables t = {N, M, P, 2U, STEPS, mode, A, B, C, Kc, Kf, MQM, S, R, Q0, m0,
                            sched, row_sensor};
    return t;
}

typedef struct {
    tvlqg_sched s;
    double xhat[N], u1[M], Q[N * N], work[TVLQG_SCHED_WORK_EXACT(N, P)];
    uint32_t rows[P];
} inst;

static tvlqg_sched_status init(inst *in, const tvlqg_sched_tables *t, double *u)
{
    return tvlqg_sched_init(&in->s, t, in->xhat, in->u1, in->Q, in->work, in->rows, u);
}

static void test_init_gives_u0(void **state)
{
    tvlqg_sched_tables t = tables(TVLQG_SCHED_LEAN);
    inst in;
    double u = 7.0;
    (void)state;
    assert_int_equal(init(&in, &t, &u), TVLQG_SCHED_OK);
    assert_true(u == -(0.1 * 1.0 + 0.2 * -1.0));
    assert_int_equal(tvlqg_sched_is_on(&t, 1U, 1U), 1);
    assert_int_equal(tvlqg_sched_is_on(&t, 2U, 0U), 0);
    assert_int_equal(tvlqg_sched_is_on(&t, 9U, 0U), 0);
}

static void test_config_errors(void **state)
{
    inst in;
    tvlqg_sched_tables t = tables(TVLQG_SCHED_LEAN);
    static const uint8_t bad_rows[P] = {0U, 5U};
    (void)state;
    assert_int_equal(tvlqg_sched_init(NULL, &t, in.xhat, in.u1, in.Q, in.work, in.rows, NULL),
                     TVLQG_SCHED_ERR_NULL);
    t.mode = 7U;
    assert_int_equal(init(&in, &t, NULL), TVLQG_SCHED_ERR_CONFIG);
    t = tables(TVLQG_SCHED_LEAN);
    t.Kf = NULL;
    assert_int_equal(init(&in, &t, NULL), TVLQG_SCHED_ERR_CONFIG);
    t = tables(TVLQG_SCHED_EXACT);
    t.R = NULL;
    assert_int_equal(init(&in, &t, NULL), TVLQG_SCHED_ERR_CONFIG);
    t = tables(TVLQG_SCHED_LEAN);
    t.row_sensor = bad_rows;
    assert_int_equal(init(&in, &t, NULL), TVLQG_SCHED_ERR_CONFIG);
    t = tables(TVLQG_SCHED_LEAN);
    t.sensors = 33U;
    assert_int_equal(init(&in, &t, NULL), TVLQG_SCHED_ERR_CONFIG);
    /* a failed init leaves the instance unusable */
    assert_int_equal(tvlqg_sched_update(&in.s, NULL, 0U, NULL, NULL),
                     TVLQG_SCHED_ERR_NOT_INITIALIZED);
}

static void test_lean_steps_and_horizon(void **state)
{
    tvlqg_sched_tables t = tables(TVLQG_SCHED_LEAN);
    inst in;
    double u0, x[N], u[M], y[P] = {2.0, NAN};
    double e, x0, x1;
    (void)state;
    assert_int_equal(init(&in, &t, &u0), TVLQG_SCHED_OK);
    /* t = 0: sensor 0 scheduled; sensor 1's NaN is ignored */
    assert_int_equal(tvlqg_sched_update(&in.s, y, 3U, x, u), TVLQG_SCHED_OK);
    e = 2.0 - (1.0 * 1.0 + 0.0 * -1.0);
    x0 = ((1.0 * 1.0 + 0.5 * -1.0) + 0.0 * u0) + 0.5 * e;
    x1 = ((0.0 * 1.0 + 0.9 * -1.0) + 1.0 * u0) + 0.1 * e;
    assert_true(x[0] == x0 && x[1] == x1);
    assert_true(u[0] == -(0.3 * x0 + 0.4 * x1));
    /* t = 1: both scheduled, sensor 1 missing -> prediction only, DEGRADED */
    y[1] = 0.0;
    assert_int_equal(tvlqg_sched_update(&in.s, y, 1U, x, u), TVLQG_SCHED_DEGRADED);
    assert_true(x[0] == ((1.0 * x0 + 0.5 * x1) + 0.0 * -(0.3 * x0 + 0.4 * x1)) + 0.0);
    /* t = 2: nothing scheduled; y may be NULL; afterwards the horizon is reached */
    assert_int_equal(tvlqg_sched_update(&in.s, NULL, 0U, x, u), TVLQG_SCHED_OK);
    assert_true(u[0] == 0.0);
    assert_int_equal(tvlqg_sched_update(&in.s, NULL, 0U, x, u), TVLQG_SCHED_ERR_PAST_HORIZON);
}

static void test_errors_change_nothing(void **state)
{
    tvlqg_sched_tables t = tables(TVLQG_SCHED_EXACT);
    inst in;
    double x[N] = {5.0, 5.0}, u[M] = {5.0}, y[P] = {INFINITY, 0.0};
    double before[N + N * N];
    (void)state;
    assert_int_equal(init(&in, &t, NULL), TVLQG_SCHED_OK);
    memcpy(before, in.xhat, sizeof in.xhat);
    memcpy(before + N, in.Q, sizeof in.Q);
    assert_int_equal(tvlqg_sched_update(&in.s, y, 1U, x, u), TVLQG_SCHED_ERR_NONFINITE_Y);
    assert_int_equal(tvlqg_sched_update(&in.s, y, 4U, x, u), TVLQG_SCHED_ERR_MASK);
    assert_int_equal(tvlqg_sched_update(&in.s, NULL, 1U, x, u), TVLQG_SCHED_ERR_NULL);
    assert_int_equal(tvlqg_sched_update(NULL, y, 1U, x, u), TVLQG_SCHED_ERR_NULL);
    assert_true(x[0] == 5.0 && x[1] == 5.0 && u[0] == 5.0);
    assert_memory_equal(before, in.xhat, sizeof in.xhat);
    assert_memory_equal(before + N, in.Q, sizeof in.Q);
    assert_int_equal(in.s.t, 0U);
    /* the missing sensor-0 reading is simply not used (exact mode: no DEGRADED) */
    assert_int_equal(tvlqg_sched_update(&in.s, y, 0U, x, u), TVLQG_SCHED_OK);
    /* no reading: Q' = A Q A' + MQM, Q'_00 = ((0 + A00 W00) + A01 W10) + MQM_00 - 0 */
    assert_true(in.Q[0] == (((0.0 + 1.0 * 1.0) + 0.5 * 0.5) + 0.1) - 0.0);
}

static void test_exact_singular_and_overflow(void **state)
{
    static const double R0[P * P] = {0.0, 0.0, 0.0, 0.5};
    static const double Qz[N * N] = {0.0, 0.0, 0.0, 0.0};
    static const double Abig[N * N] = {1e300, 1e300, 0.0, 1e300};
    tvlqg_sched_tables t = tables(TVLQG_SCHED_EXACT);
    inst in;
    double y[P] = {0.0, 0.0};
    (void)state;
    t.R = R0; /* sensor 0 noise-free and Q0 = 0: V = 0 */
    t.Q0 = Qz;
    assert_int_equal(init(&in, &t, NULL), TVLQG_SCHED_OK);
    assert_int_equal(tvlqg_sched_update(&in.s, y, 3U, NULL, NULL), TVLQG_SCHED_ERR_SINGULAR);
    assert_int_equal(in.s.t, 0U);
    t = tables(TVLQG_SCHED_EXACT);
    t.A = Abig;
    assert_int_equal(init(&in, &t, NULL), TVLQG_SCHED_OK);
    in.xhat[0] = 1e300;
    assert_int_equal(tvlqg_sched_update(&in.s, y, 3U, NULL, NULL), TVLQG_SCHED_ERR_NONFINITE_EST);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_init_gives_u0),
        cmocka_unit_test(test_config_errors),
        cmocka_unit_test(test_lean_steps_and_horizon),
        cmocka_unit_test(test_errors_change_nothing),
        cmocka_unit_test(test_exact_singular_and_overflow),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
