/* cmocka: two generated controllers with different prefixes, sizes and scalar types in one
 * binary (ex1f: paper Example 1 as float, n = m = 1, d = 5; ex2d: paper Example 2 as double,
 * n = m = 2, d = 3), linked against one runtime. Interleaving their steps must give exactly
 * the inputs each gives when run alone: no shared state, no symbol clash.
 */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <string.h>
#include <cmocka.h>

#include "ex1f.h"
#include "ex2d.h"

#define K 5

static void run_ex1f(ex1f_ctrl *c, int k, float *u)
{
    float x[EX1F_N];
    x[0] = 1.0f - 0.25f * (float)k;
    assert_int_equal(ex1f_step(c, x, u), TVLQG_OK);
}

static void run_ex2d(ex2d_ctrl *c, int k, double *u)
{
    double x[EX2D_N];
    x[0] = 0.5 * (double)k;
    x[1] = -1.0 + 0.125 * (double)k;
    assert_int_equal(ex2d_step(c, x, u), TVLQG_OK);
}

static void test_sizes_and_types(void **state)
{
    (void)state;
    assert_int_equal(EX1F_N, 1);
    assert_int_equal(EX1F_M, 1);
    assert_int_equal(EX1F_D, 5);
    assert_int_equal(EX2D_N, 2);
    assert_int_equal(EX2D_M, 2);
    assert_int_equal(EX2D_D, 3);
    assert_int_equal(sizeof(ex1f_scalar), sizeof(float));
    assert_int_equal(sizeof(ex2d_scalar), sizeof(double));
    assert_int_equal(EX1F_SCALAR_IS_DOUBLE, 0);
    assert_int_equal(EX2D_SCALAR_IS_DOUBLE, 1);
    assert_ptr_equal(ex1f_gains.Kx != NULL, 1);
    assert_true((const void *)&ex1f_gains != (const void *)&ex2d_gains);
}

static void test_interleaved_equals_alone(void **state)
{
    ex1f_ctrl a;
    ex2d_ctrl b;
    float ua_alone[K], ua[K];
    double ub_alone[K][EX2D_M], ub[K][EX2D_M];
    int k;
    (void)state;

    assert_int_equal(ex1f_init(&a), TVLQG_OK);
    for (k = 0; k < K; ++k) run_ex1f(&a, k, &ua_alone[k]);
    assert_int_equal(ex2d_init(&b), TVLQG_OK);
    for (k = 0; k < K; ++k) run_ex2d(&b, k, ub_alone[k]);

    assert_int_equal(ex1f_init(&a), TVLQG_OK);
    assert_int_equal(ex2d_init(&b), TVLQG_OK);
    for (k = 0; k < K; ++k) {
        run_ex2d(&b, k, ub[k]);
        run_ex1f(&a, k, &ua[k]);
    }
    assert_memory_equal(ua, ua_alone, sizeof ua);
    assert_memory_equal(ub, ub_alone, sizeof ub);
    assert_int_equal(a.core.k, K);
    assert_int_equal(b.core.k, K);
}

static void test_init_with_history(void **state)
{
    ex1f_ctrl a, c;
    float u1, u2;
    float hist[EX1F_D * EX1F_M];
    int j;
    (void)state;
    for (j = 0; j < (int)(EX1F_D * EX1F_M); ++j) hist[j] = ex1f_gains.u_past[j];
    assert_int_equal(ex1f_init(&a), TVLQG_OK);
    assert_int_equal(ex1f_init_with(&c, hist), TVLQG_OK);
    run_ex1f(&a, 0, &u1);
    run_ex1f(&c, 0, &u2);
    assert_memory_equal(&u1, &u2, sizeof u1);
    assert_int_equal(ex1f_init_with(&c, NULL), TVLQG_ERR_NULL);
    assert_int_equal(ex1f_init(NULL), TVLQG_ERR_NULL);
    assert_int_equal(ex2d_step(NULL, NULL, NULL), TVLQG_ERR_NULL);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_sizes_and_types),
        cmocka_unit_test(test_interleaved_equals_alone),
        cmocka_unit_test(test_init_with_history),
    };
    return cmocka_run_group_tests_name("two generated controllers", tests, NULL, NULL);
}
