/* tvlqg_ctrl_f64.c: the double build of the tvlqg runtime (see tvlqg_ctrl.h). */
#include <stddef.h>
#include <stdint.h>

#include "tvlqg_ctrl.h"

#define TVLQG_T double
#define TVLQG_FN(x) x##_f64
#define TVLQG_GAINS tvlqg_gains_f64
#define TVLQG_CTRL tvlqg_ctrl_f64

#include "tvlqg_ctrl_impl.inc"
