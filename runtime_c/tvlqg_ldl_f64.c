/* tvlqg_ldl_f64.c: the double build of the LDL' kernel (see tvlqg_ldl.h). */
#include <stddef.h>
#include <stdint.h>

#include "tvlqg_ldl.h"

#define TVLQG_T double
#define TVLQG_FN(x) x##_f64
#define TVLQG_PIVOT_RTOL TVLQG_LDL_PIVOT_RTOL_F64

#include "tvlqg_ldl_impl.inc"
