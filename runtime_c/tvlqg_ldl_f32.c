/* tvlqg_ldl_f32.c: the float build of the LDL' kernel (see tvlqg_ldl.h). */
#include <stddef.h>
#include <stdint.h>

#include "tvlqg_ldl.h"

#define TVLQG_T float
#define TVLQG_FN(x) x##_f32
#define TVLQG_PIVOT_RTOL TVLQG_LDL_PIVOT_RTOL_F32

#include "tvlqg_ldl_impl.inc"
