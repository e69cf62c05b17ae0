/**
 * @file tvlqg_ctrl.h
 * @brief tvlqg runtime: the fixed-memory step of the optimal delay-compensating LQG law.
 *
 * The law, with the gains precomputed offline by `tvlqg generate` (docs/derivation.md; seed 000,
 * Theorem 2, eq. (27)):
 *
 *     u_k = -( Kx[k] x_k + sum_{j=0..d-1} Ku[k][j] u_{k-d+j} + k_off[k] )
 *
 * The same hand-written runtime serves every generated controller. It never allocates, keeps
 * no global state, reads only `const` gain tables and a caller-owned instance, and calls no
 * libm function. Two scalar builds exist side by side: `_f32` (float) and `_f64` (double).
 *
 * Array layouts (row-major, flattened, T = steps):
 *   Kx    [T][m][n]     Kx[(k*m + i)*n + j]          multiplies x_k[j] in row i
 *   Ku    [T][d][m][m]  Ku[((k*d + j)*m + a)*m + b]  multiplies u_{k-d+j}[b] in row a
 *   k_off [T][m]        k_off[k*m + i]
 *   u_hist ring of d rows of m entries, physical row (head + j) mod d holds u_{k-d+j}
 * Stationary tables (*_inf) have the same layouts with T = 1.
 *
 * Operation order of the step (the Python golden model `tvlqg.verify.golden.controller` mirrors
 * it exactly; build with -ffp-contract=off so no multiply-add is fused): for every row i,
 *     acc = 0; acc += Kx[i][j] * x[j] for j = 0..n-1;
 *     acc += Ku[j][i][b] * u_{k-d+j}[b] for j = 0..d-1 (oldest input first), b = 0..m-1;
 *     acc += k_off[i]; u[i] = -acc.
 *
 * Policies (see docs/c_runtime.md):
 *   - On every error status the instance is left untouched (k and the ring do not change) and,
 *     when u_out and the sizes are known, u_out is set to all zeros (the "no actuation" input).
 *   - Statuses are the tvlqg_status codes of tvlqg_status.h, shared with the other runtimes:
 *     a NULL pointer gives TVLQG_ERR_NULL; a non-finite entry of x gives
 *     TVLQG_ERR_NONFINITE_ARG; a non-finite computed input (overflow) gives
 *     TVLQG_ERR_NONFINITE_RESULT.
 *   - Past the horizon (k >= steps): TVLQG_PAST_ERROR returns TVLQG_ERR_PAST_HORIZON,
 *     TVLQG_PAST_HOLD reuses the gains of step steps-1, TVLQG_PAST_STATIONARY uses the
 *     stationary tables. The step counter saturates at UINT32_MAX.
 */
#ifndef TVLQG_CTRL_H
#define TVLQG_CTRL_H

#include <stdint.h>

#include "tvlqg_status.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Runtime interface version; generated code checks it at compile time. */
#define TVLQG_RUNTIME_API_VERSION 2

/** What the step does once k reaches the number of stored steps (chosen at generation). */
typedef enum {
    TVLQG_PAST_ERROR = 0,      /**< return TVLQG_ERR_PAST_HORIZON and a zero input */
    TVLQG_PAST_HOLD = 1,       /**< keep using the gains of the last stored step */
    TVLQG_PAST_STATIONARY = 2  /**< use the stationary gains (Kx_inf, Ku_inf, k_off_inf) */
} tvlqg_past_horizon;

/**
 * Gain tables of one controller (float build). Generated as one `const` object per controller;
 * all pointers refer to `static const` arrays. A pointer to an empty table is NULL.
 */
typedef struct {
    uint32_t n;              /**< states */
    uint32_t m;              /**< inputs */
    uint32_t d;              /**< largest input delay (ring rows) */
    uint32_t steps;          /**< stored time-varying steps T (0 for a purely stationary law) */
    uint32_t past_horizon;   /**< a tvlqg_past_horizon value */
    const float *Kx;         /**< [steps][m][n], NULL if steps == 0 */
    const float *Ku;         /**< [steps][d][m][m], NULL if steps == 0 or d == 0 */
    const float *k_off;      /**< [steps][m], NULL if steps == 0 */
    const float *Kx_inf;     /**< [m][n] stationary, NULL unless past_horizon is STATIONARY */
    const float *Ku_inf;     /**< [d][m][m] stationary, NULL unless STATIONARY and d > 0 */
    const float *k_off_inf;  /**< [m] stationary, NULL unless STATIONARY */
    const float *u_past;     /**< [d][m] designed u_{-d}..u_{-1} (row 0 oldest), NULL if d == 0 */
} tvlqg_gains_f32;

/** Gain tables of one controller (double build); fields as in tvlqg_gains_f32. */
typedef struct {
    uint32_t n;
    uint32_t m;
    uint32_t d;
    uint32_t steps;
    uint32_t past_horizon;
    const double *Kx;
    const double *Ku;
    const double *k_off;
    const double *Kx_inf;
    const double *Ku_inf;
    const double *k_off_inf;
    const double *u_past;
} tvlqg_gains_f64;

/**
 * Controller instance (float build), caller-owned. Do not copy an initialised instance
 * (u_hist may point into the enclosing generated struct); initialise each copy instead.
 */
typedef struct {
    const tvlqg_gains_f32 *gains; /**< NULL until a successful init */
    float *u_hist;                /**< ring of d*m inputs, caller-owned; NULL if d == 0 */
    uint32_t head;                /**< physical ring row holding u_{k-d} */
    uint32_t k;                   /**< index of the next step; saturates at UINT32_MAX */
} tvlqg_ctrl_f32;

/** Controller instance (double build); fields as in tvlqg_ctrl_f32. */
typedef struct {
    const tvlqg_gains_f64 *gains;
    double *u_hist;
    uint32_t head;
    uint32_t k;
} tvlqg_ctrl_f64;

/**
 * @brief Initialise an instance: k = 0, ring filled with u_{-d}..u_{-1}.
 * @param[out] ctrl    instance to initialise (on failure its gains pointer is set to NULL)
 * @param[in]  gains   controller tables, validated here
 * @param[in]  u_hist  caller-owned ring of gains->d * gains->m floats (may be NULL iff d == 0)
 * @param[in]  u_past  [d][m] initial inputs, row 0 = u_{-d} (may be NULL iff d == 0)
 * @return TVLQG_OK, TVLQG_ERR_NULL or TVLQG_ERR_CONFIG
 */
tvlqg_status tvlqg_ctrl_init_f32(tvlqg_ctrl_f32 *ctrl, const tvlqg_gains_f32 *gains,
                                 float *u_hist, const float *u_past);

/**
 * @brief One control step: u_out = u_k, then push u_k into the ring and advance k.
 * @param[in,out] ctrl   initialised instance
 * @param[in]     x      [n] state x_k (must not overlap u_out)
 * @param[out]    u_out  [m] input u_k; all zeros on any error (when ctrl is usable)
 * @return TVLQG_OK or an error status; on error the instance is unchanged
 */
tvlqg_status tvlqg_ctrl_step_f32(tvlqg_ctrl_f32 *ctrl, const float *x, float *u_out);

/** @brief Double build of tvlqg_ctrl_init_f32. */
tvlqg_status tvlqg_ctrl_init_f64(tvlqg_ctrl_f64 *ctrl, const tvlqg_gains_f64 *gains,
                                 double *u_hist, const double *u_past);

/** @brief Double build of tvlqg_ctrl_step_f32. */
tvlqg_status tvlqg_ctrl_step_f64(tvlqg_ctrl_f64 *ctrl, const double *x, double *u_out);

#ifdef __cplusplus
}
#endif

#endif /* TVLQG_CTRL_H */
