/* tvlqg_sched_f64.c: the double build of the schedule runtime (see tvlqg_sched.h). */
#include <stddef.h>
#include <stdint.h>

#include "tvlqg_ldl.h"
#include "tvlqg_sched.h"

#define TVLQG_T double
#define TVLQG_FN(x) x##_f64
#define TVLQG_SCHED_TABLES tvlqg_sched_tables_f64
#define TVLQG_SCHED tvlqg_sched_f64

#include "tvlqg_sched_impl.inc"
