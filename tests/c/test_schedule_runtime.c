/* cmocka tests of the schedule runtime (runtime_c/tvlqg_sched.h), float and double builds:
 * every status, outputs zeroed and nothing changed on an error, the lean and exact handling of
 * a missed reading (reported in the info word, not as a status). Hand-built tables: n = 2,
 * m = 1, two sensors of one row each, three steps. */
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

static const uint8_t sched_bits[STEPS] = {1U, 3U, 0U};
static const uint8_t row_sensor[P] = {0U, 1U};

#define T double
#define SFX(x) x##_f64
#define TABLES tvlqg_sched_tables_f64
#define SCHED tvlqg_sched_f64
#define BIG 1e300
#include "test_schedule_cases.inc"
#undef T
#undef SFX
#undef TABLES
#undef SCHED
#undef BIG

#define T float
#define SFX(x) x##_f32
#define TABLES tvlqg_sched_tables_f32
#define SCHED tvlqg_sched_f32
#define BIG 1e30
#include "test_schedule_cases.inc"

#define BOTH(name) cmocka_unit_test(name##_f64), cmocka_unit_test(name##_f32)

int main(void)
{
    const struct CMUnitTest tests[] = {
        BOTH(test_init_gives_u0),
        BOTH(test_config_errors),
        BOTH(test_lean_steps_and_horizon),
        BOTH(test_errors_change_nothing),
        BOTH(test_exact_singular_and_overflow),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
