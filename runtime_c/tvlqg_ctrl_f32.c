/* tvlqg_ctrl_f32.c: the float build of the tvlqg runtime (see tvlqg_ctrl.h). */
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "tvlqg_ctrl.h"

#define TVLQG_T float
#define TVLQG_BITS uint32_t
#define TVLQG_EXP_MASK ((uint32_t)0x7F800000UL)
#define TVLQG_FN(x) x##_f32
#define TVLQG_GAINS tvlqg_gains_f32
#define TVLQG_CTRL tvlqg_ctrl_f32

#include "tvlqg_ctrl_impl.inc"
