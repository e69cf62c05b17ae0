/* tvlqg_ctrl_f64.c: the double build of the tvlqg runtime (see tvlqg_ctrl.h). */
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "tvlqg_ctrl.h"

#define TVLQG_T double
#define TVLQG_BITS uint64_t
#define TVLQG_EXP_MASK ((uint64_t)0x7FF0000000000000ULL)
#define TVLQG_FN(x) x##_f64
#define TVLQG_GAINS tvlqg_gains_f64
#define TVLQG_CTRL tvlqg_ctrl_f64

#include "tvlqg_ctrl_impl.inc"
