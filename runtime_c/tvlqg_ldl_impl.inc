/*
 * tvlqg_ldl_impl.inc: the LDL' factorisation and solve, written once for both scalar builds
 * (operation order in tvlqg_ldl.h). Included by tvlqg_ldl_f32.c and tvlqg_ldl_f64.c after they
 * define
 *   TVLQG_T           the scalar type
 *   TVLQG_FN(x)       the name suffix (x##_f32 or x##_f64)
 *   TVLQG_PIVOT_RTOL  the pivot threshold
 * Finiteness is (v - v) == 0, false exactly for NaN and +-Inf (do not build with -ffast-math).
 */

#define TVLQG_IS_FINITE(v) (((v) - (v)) == (TVLQG_T)0)

tvlqg_status TVLQG_FN(tvlqg_ldl_factor)(TVLQG_T *S, uint32_t q)
{
    uint32_t j, a, b;
    for (j = 0U; j < q; ++j) {
        TVLQG_T dj = S[(size_t)j * q + j];
        const TVLQG_T sjj = dj;
        for (b = 0U; b < j; ++b) {
            const TVLQG_T ljb = S[(size_t)j * q + b];
            dj -= ljb * (ljb * S[(size_t)b * q + b]);
        }
        if (!TVLQG_IS_FINITE(dj) || !(dj > (TVLQG_T)0 && dj > sjj * TVLQG_PIVOT_RTOL)) {
            return TVLQG_ERR_SINGULAR;
        }
        S[(size_t)j * q + j] = dj;
        for (a = j + 1U; a < q; ++a) {
            TVLQG_T acc = S[(size_t)a * q + j];
            for (b = 0U; b < j; ++b) {
                acc -= S[(size_t)a * q + b] * (S[(size_t)j * q + b] * S[(size_t)b * q + b]);
            }
            S[(size_t)a * q + j] = acc / dj;
        }
    }
    return TVLQG_OK;
}

void TVLQG_FN(tvlqg_ldl_solve)(const TVLQG_T *S, uint32_t q, TVLQG_T *y)
{
    uint32_t a, b;
    for (a = 0U; a < q; ++a) { /* forward: unit L */
        TVLQG_T acc = y[a];
        for (b = 0U; b < a; ++b) {
            acc -= S[(size_t)a * q + b] * y[b];
        }
        y[a] = acc;
    }
    for (a = 0U; a < q; ++a) { /* diagonal */
        y[a] = y[a] / S[(size_t)a * q + a];
    }
    for (a = q; a-- > 0U;) { /* backward: L' */
        TVLQG_T acc = y[a];
        for (b = a + 1U; b < q; ++b) {
            acc -= S[(size_t)b * q + a] * y[b];
        }
        y[a] = acc;
    }
}

#undef TVLQG_IS_FINITE
