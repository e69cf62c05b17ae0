/* tvlqg_est_f32.c: the float build of the tvlqg output-feedback estimator (see tvlqg_est.h). */
#include <stddef.h>
#include <stdint.h>

#include "tvlqg_est.h"
#include "tvlqg_ldl.h"

#define TVLQG_T float
#define TVLQG_FN(x) x##_f32
#define TVLQG_EST_TABLES tvlqg_est_tables_f32
#define TVLQG_EST tvlqg_est_f32
#define TVLQG_CTRL tvlqg_ctrl_f32

#include "tvlqg_est_impl.inc"
