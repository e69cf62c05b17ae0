/* tvlqg_sched_f32.c: the float build of the schedule runtime (see tvlqg_sched.h). */
#include <stddef.h>
#include <stdint.h>

#include "tvlqg_ldl.h"
#include "tvlqg_sched.h"

#define TVLQG_T float
#define TVLQG_FN(x) x##_f32
#define TVLQG_SCHED_TABLES tvlqg_sched_tables_f32
#define TVLQG_SCHED tvlqg_sched_f32

#include "tvlqg_sched_impl.inc"
