/* tvlqg_est_f64.c: the double build of the tvlqg output-feedback estimator (see tvlqg_est.h). */
#include <stddef.h>
#include <stdint.h>

#include "tvlqg_est.h"
#include "tvlqg_ldl.h"

#define TVLQG_T double
#define TVLQG_FN(x) x##_f64
#define TVLQG_EST_TABLES tvlqg_est_tables_f64
#define TVLQG_EST tvlqg_est_f64
#define TVLQG_CTRL tvlqg_ctrl_f64

#include "tvlqg_est_impl.inc"
