/* cmocka: one tvlqg_status for every runtime. The same failure class gives the same code from
 * the state-feedback controller (tvlqg_ctrl.h) and the sensors runtime (tvlqg_lqg.h), in both
 * scalar builds: NULL instance, not initialised, inconsistent tables, past the horizon, a NaN or
 * infinite argument, an overflowed result; and the outputs are the fallback (zero) on each error.
 * Linked with every runtime object at once (no symbol is defined twice). Tiny hand-built tables:
 * n = m = q = 1, two steps, the error policy past the horizon. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include <cmocka.h>

#include "tvlqg_ctrl.h"
#include "tvlqg_lqg.h"

typedef struct {
    tvlqg_status null_instance, not_initialized, config, past_horizon, nonfinite_arg,
        nonfinite_result;
} failure_codes;

#define T double
#define SFX(x) x##_f64
#define BIG 1e300
#include "test_status_family.inc"
#undef T
#undef SFX
#undef BIG

#define T float
#define SFX(x) x##_f32
#define BIG 1e30f
#include "test_status_family.inc"

static void assert_expected_codes(const failure_codes *c)
{
    assert_int_equal(c->null_instance, TVLQG_ERR_NULL);
    assert_int_equal(c->not_initialized, TVLQG_ERR_NOT_INITIALIZED);
    assert_int_equal(c->config, TVLQG_ERR_CONFIG);
    assert_int_equal(c->past_horizon, TVLQG_ERR_PAST_HORIZON);
    assert_int_equal(c->nonfinite_arg, TVLQG_ERR_NONFINITE_ARG);
    assert_int_equal(c->nonfinite_result, TVLQG_ERR_NONFINITE_RESULT);
}

static void test_same_code_for_the_same_failure(void **state)
{
    failure_codes all[4];
    unsigned i;
    (void)state;
    all[0] = ctrl_codes_f64();
    all[1] = lqg_codes_f64();
    all[2] = ctrl_codes_f32();
    all[3] = lqg_codes_f32();
    for (i = 0U; i < 4U; ++i) {
        assert_expected_codes(&all[i]);
        assert_memory_equal(&all[i], &all[0], sizeof all[0]);
    }
}

static void test_one_name_function(void **state)
{
    (void)state;
    assert_int_equal(TVLQG_OK, 0);
    assert_string_equal(tvlqg_status_name(TVLQG_ERR_NONFINITE_ARG), "non-finite argument");
    assert_string_equal(tvlqg_status_name(TVLQG_ERR_SINGULAR), "singular innovation covariance");
    assert_string_equal(tvlqg_status_name(TVLQG_ERR_MASK), "mask names a sensor that does not exist");
    /* the sensors runtime's API-3 names still compile and mean the family's codes */
    assert_int_equal(TVLQG_ERR_LQG_CORRUPT, TVLQG_ERR_CORRUPT);
    assert_int_equal(TVLQG_ERR_LQG_TABLES_CRC, TVLQG_ERR_CORRUPT);
    assert_int_equal(TVLQG_ERR_LQG_RANGE, TVLQG_ERR_RANGE);
    assert_string_equal(tvlqg_status_name(TVLQG_ERR_RANGE), "initial value out of range");
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_same_code_for_the_same_failure),
        cmocka_unit_test(test_one_name_function),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
