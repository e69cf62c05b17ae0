/**
 * @file tvlqg_ldl.h
 * @brief tvlqg runtime: the LDL' factorisation and solve of a small symmetric positive definite
 *        matrix, used by the sensors runtime (tvlqg_lqg.h).
 *
 * No pivoting and no square root (so no libm): the innovation covariances it factors are
 * positive definite by construction (a noise covariance is added). Two scalar builds, `_f32` and
 * `_f64`. Build with -ffp-contract=off: the golden models (tvlqg.verify.golden.ldl) mirror the
 * operation order below bit for bit.
 *
 * Layout: S is q x q, row-major, row stride q; only the lower triangle (a >= b) is read. After a
 * successful factorisation S holds D on the diagonal (S[j][j] = d_j) and the unit lower factor
 * L below it (S[a][j] = l_aj, a > j); the strict upper triangle is not touched.
 *
 * Operation order (every sum in increasing index order, one rounding per multiply and add):
 *   for j = 0..q-1:
 *     d_j = S_jj; d_j = d_j - l_jb (l_jb d_b) for b = 0..j-1;
 *     refused unless d_j is finite, d_j > 0 and d_j > S_jj * rtol (S_jj the entry before);
 *     for a = j+1..q-1: l_aj = S_aj; l_aj = l_aj - l_ab (l_jb d_b) for b = 0..j-1; l_aj = l_aj / d_j.
 *   solve (L D L') x = y in place: forward y_a = y_a - l_ab y_b (b = 0..a-1, a increasing);
 *     y_a = y_a / d_a; backward y_a = y_a - l_ba y_b (b = a+1..q-1, a decreasing).
 */
#ifndef TVLQG_LDL_H
#define TVLQG_LDL_H

#include <stdint.h>

#include "tvlqg_status.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Pivot threshold relative to the diagonal entry: 2^-17 (float), 2^-46 (double). */
#define TVLQG_LDL_PIVOT_RTOL_F32 7.62939453125e-06f
#define TVLQG_LDL_PIVOT_RTOL_F64 1.4210854715202004e-14

/**
 * @brief Factor S = L D L' in place (float build).
 * @param[in,out] S [q][q] row-major; the lower triangle is read, then replaced by D and L
 * @param[in]     q order of S (0 is a no-op)
 * @return TVLQG_OK, or TVLQG_ERR_SINGULAR if a pivot is not finite, not > 0 or not above
 *         TVLQG_LDL_PIVOT_RTOL_F32 times its diagonal entry (S is then partly overwritten)
 */
tvlqg_status tvlqg_ldl_factor_f32(float *S, uint32_t q);

/**
 * @brief Solve (L D L') x = y in place (float build).
 * @param[in]     S [q][q] as left by a successful tvlqg_ldl_factor_f32
 * @param[in]     q order of S
 * @param[in,out] y [q] right-hand side on entry, the solution x on return
 */
void tvlqg_ldl_solve_f32(const float *S, uint32_t q, float *y);

/** @brief Double build of tvlqg_ldl_factor_f32 (threshold TVLQG_LDL_PIVOT_RTOL_F64). */
tvlqg_status tvlqg_ldl_factor_f64(double *S, uint32_t q);

/** @brief Double build of tvlqg_ldl_solve_f32. */
void tvlqg_ldl_solve_f64(const double *S, uint32_t q, double *y);

#ifdef __cplusplus
}
#endif

#endif /* TVLQG_LDL_H */
