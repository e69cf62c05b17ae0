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
 * Contract (docs/c_runtime.md, "Contract"): time never slips. Every call of step on an
 * initialised instance whose indices are in range pushes exactly one input into the ring and
 * advances k by one, whatever its status, and that input is what it wrote to u_out:
 *   - TVLQG_OK: u_k clamped to [u_min, u_max] (clamp, then push);
 *   - an error status (TVLQG_ERR_NULL for x or u_out, TVLQG_ERR_NONFINITE_ARG for a NaN/Inf
 *     entry of x, TVLQG_ERR_NONFINITE_RESULT for an overflowed u_k, TVLQG_ERR_PAST_HORIZON past
 *     the stored steps under TVLQG_PAST_ERROR): the fallback of the descriptor's on_error,
 *     zero (TVLQG_ON_ERROR_ZERO) or the last applied input (TVLQG_ON_ERROR_HOLD), clamped to
 *     the limits (a held value that is not finite is replaced by zero). u is finite and within
 *     the limits after every call, so the caller may apply u_out unconditionally.
 * The calls that cannot push are refused and change nothing: a NULL instance (TVLQG_ERR_NULL),
 * an instance never initialised or whose init failed (TVLQG_ERR_NOT_INITIALIZED: checked by a
 * magic word, so garbage memory is refused too; u_out not written), an instance whose ring head
 * is out of range (TVLQG_ERR_CORRUPT: no out-of-bounds access; u_out gets the zero fallback
 * clamped to the limits; re-initialise). Past the horizon TVLQG_PAST_HOLD reuses the gains of
 * step steps-1, TVLQG_PAST_STATIONARY the stationary tables. k saturates at UINT32_MAX.
 * tvlqg_ctrl_applied replaces the input just pushed by what the actuator really applied;
 * tvlqg_ctrl_track runs a step whose input was chosen outside (manual mode, start-up, bumpless
 * transfer). Finiteness is read from the bits (no IEEE comparison, no libm); the build must not
 * use -ffast-math or -ffinite-math-only (refused below).
 */
#ifndef TVLQG_CTRL_H
#define TVLQG_CTRL_H

#include <stdint.h>

#include "tvlqg_status.h"

/* The finiteness tests and the clamp rely on IEEE NaN and infinity: a build that assumes there
   are none would silently remove every check of this runtime. */
#if defined(__FAST_MATH__)
#error "tvlqg_ctrl.h: do not build the tvlqg runtime with -ffast-math (it removes the NaN/Inf checks)"
#endif
#if defined(__FINITE_MATH_ONLY__) && __FINITE_MATH_ONLY__
#error "tvlqg_ctrl.h: do not build the tvlqg runtime with -ffinite-math-only (it removes the NaN/Inf checks)"
#endif

#ifdef __cplusplus
extern "C" {
#endif

/** Runtime interface version; generated code checks it at compile time. 3: actuator limits,
 *  the fallback input, applied/track/step_index, the magic word and index checks. */
#define TVLQG_RUNTIME_API_VERSION 3

/** Defined by a runtime that has tvlqg_ctrl_select (controller families). */
#define TVLQG_CTRL_HAS_SELECT 1

/** The magic word of an initialised instance (init sets it, a failed init clears it). */
#define TVLQG_CTRL_MAGIC 0x7C71C7A5UL

/** What the step does once k reaches the number of stored steps (chosen at generation). */
typedef enum {
    TVLQG_PAST_ERROR = 0,      /**< return TVLQG_ERR_PAST_HORIZON and the fallback input */
    TVLQG_PAST_HOLD = 1,       /**< keep using the gains of the last stored step */
    TVLQG_PAST_STATIONARY = 2  /**< use the stationary gains (Kx_inf, Ku_inf, k_off_inf) */
} tvlqg_past_horizon;

/** The input a failed step outputs and records (the spec's [actuator] on_error). */
typedef enum {
    TVLQG_ON_ERROR_ZERO = 0,     /**< zero, clamped to the limits */
    TVLQG_ON_ERROR_HOLD = 1      /**< the last applied input (u_{k-1}), clamped to the limits */
} tvlqg_on_error;

/** Rows of the caller-owned input history of a controller: d, or 1 when d = 0 and the fallback
 *  holds the last applied input (the row that holds it), else 0. */
#define TVLQG_CTRL_HIST_ROWS(d, on_error) \
    ((d) > 0U ? (d) : ((on_error) == (uint32_t)TVLQG_ON_ERROR_HOLD ? 1U : 0U))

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
    uint32_t on_error;       /**< a tvlqg_on_error value */
    uint32_t tables_crc32;   /**< CRC-32 of the tables below (tvlqg_ctrl_tables_check_f32);
                                  not read by init or step */
    const float *Kx;         /**< [steps][m][n], NULL if steps == 0 */
    const float *Ku;         /**< [steps][d][m][m], NULL if steps == 0 or d == 0 */
    const float *k_off;      /**< [steps][m], NULL if steps == 0 */
    const float *Kx_inf;     /**< [m][n] stationary, NULL unless past_horizon is STATIONARY */
    const float *Ku_inf;     /**< [d][m][m] stationary, NULL unless STATIONARY and d > 0 */
    const float *k_off_inf;  /**< [m] stationary, NULL unless STATIONARY */
    const float *u_past;     /**< [d][m] designed u_{-d}..u_{-1} (row 0 oldest), NULL if d == 0 */
    const float *u_min;      /**< [m] lower limits (clamp), NULL for none; u_min[i] < u_max[i] */
    const float *u_max;      /**< [m] upper limits (clamp), NULL for none */
} tvlqg_gains_f32;

/** Gain tables of one controller (double build); fields as in tvlqg_gains_f32. */
typedef struct {
    uint32_t n;
    uint32_t m;
    uint32_t d;
    uint32_t steps;
    uint32_t past_horizon;
    uint32_t on_error;
    uint32_t tables_crc32;
    const double *Kx;
    const double *Ku;
    const double *k_off;
    const double *Kx_inf;
    const double *Ku_inf;
    const double *k_off_inf;
    const double *u_past;
    const double *u_min;
    const double *u_max;
} tvlqg_gains_f64;

/**
 * Controller instance (float build), caller-owned. Do not copy an initialised instance
 * (u_hist may point into the enclosing generated struct); initialise each copy instead.
 */
typedef struct {
    const tvlqg_gains_f32 *gains; /**< NULL until a successful init */
    float *u_hist;                /**< ring of TVLQG_CTRL_HIST_ROWS(d, on_error) rows of m inputs,
                                       caller-owned; NULL when that is 0 */
    uint32_t head;                /**< physical ring row holding u_{k-d} (0 when d == 0) */
    uint32_t k;                   /**< index of the next step; saturates at UINT32_MAX */
    uint32_t magic;               /**< TVLQG_CTRL_MAGIC once initialised */
} tvlqg_ctrl_f32;

/** Controller instance (double build); fields as in tvlqg_ctrl_f32. */
typedef struct {
    const tvlqg_gains_f64 *gains;
    double *u_hist;
    uint32_t head;
    uint32_t k;
    uint32_t magic;
} tvlqg_ctrl_f64;

/**
 * @brief Initialise an instance: k = 0, ring filled with u_{-d}..u_{-1}.
 * @param[out] ctrl    instance to initialise (on failure it is left not initialised)
 * @param[in]  gains   controller tables, validated here (sizes, tables, policies, limits)
 * @param[in]  u_hist  caller-owned ring of TVLQG_CTRL_HIST_ROWS(d, on_error) * m floats (may be
 *                     NULL iff that is 0); with d = 0 and the hold fallback its one row holds
 *                     the last applied input, zero (clamped) at init
 * @param[in]  u_past  [d][m] initial inputs, row 0 = u_{-d} (may be NULL iff d == 0): every
 *                     entry finite and within the limits
 * @return TVLQG_OK, TVLQG_ERR_NULL, TVLQG_ERR_CONFIG, TVLQG_ERR_NONFINITE_ARG (a NaN/Inf in
 *         u_past) or TVLQG_ERR_LIMITS (an entry of u_past outside [u_min, u_max])
 */
tvlqg_status tvlqg_ctrl_init_f32(tvlqg_ctrl_f32 *ctrl, const tvlqg_gains_f32 *gains,
                                 float *u_hist, const float *u_past);

/**
 * @brief One control step: u_out = u_k clamped, pushed into the ring, k advanced; on an error
 *        the fallback input instead (see the contract at the top of this file).
 * @param[in,out] ctrl   initialised instance
 * @param[in]     x      [n] state x_k (must not overlap u_out)
 * @param[out]    u_out  [m] input u_k, or the fallback on an error status
 * @return TVLQG_OK or an error status
 */
tvlqg_status tvlqg_ctrl_step_f32(tvlqg_ctrl_f32 *ctrl, const float *x, float *u_out);

/**
 * @brief The actuator really applied u (after external limits, a rate limiter, ...): it
 *        replaces the input last pushed (u_{k-1}; after init, u_{-1}). Call it before the next
 *        step. u is recorded as given, not clamped.
 * @return TVLQG_OK; TVLQG_ERR_NULL, TVLQG_ERR_NOT_INITIALIZED, TVLQG_ERR_CORRUPT or
 *         TVLQG_ERR_NONFINITE_ARG (a NaN/Inf entry of u) with the instance unchanged
 */
tvlqg_status tvlqg_ctrl_applied_f32(tvlqg_ctrl_f32 *ctrl, const float *u);

/**
 * @brief A step whose input u was chosen outside the law: u is pushed into the ring (as given,
 *        not clamped) and k advances, as a step would. x, the state of that step, is not read
 *        by the state-feedback law (its memory is the ring and k) and may be NULL.
 * @return TVLQG_OK; TVLQG_ERR_NULL or TVLQG_ERR_NONFINITE_ARG for a NULL or non-finite u (the
 *         fallback is pushed instead and k still advances); TVLQG_ERR_NULL (NULL instance),
 *         TVLQG_ERR_NOT_INITIALIZED or TVLQG_ERR_CORRUPT with the instance unchanged
 */
tvlqg_status tvlqg_ctrl_track_f32(tvlqg_ctrl_f32 *ctrl, const float *x, const float *u);

/**
 * @brief Switch an initialised instance to other tables (a member of a controller family) at
 *        run time: the ring of past inputs, its head and k carry over, so the next step is the
 *        new law's step k on the inputs the plant really got (no bump). It checks the new
 *        descriptor as init does (O(m), for the limits) but does not compute the tables' CRC
 *        (call tvlqg_ctrl_tables_check_f32 on every member at start-up).
 * @param[in,out] ctrl   initialised instance
 * @param[in]     gains  the new tables: valid (as init checks them) and with the instance's n,
 *                       m, d, steps, past_horizon and on_error (the limits may differ)
 * @return TVLQG_OK; TVLQG_ERR_NULL (ctrl or gains), TVLQG_ERR_NOT_INITIALIZED,
 *         TVLQG_ERR_CORRUPT or TVLQG_ERR_CONFIG (invalid tables, other sizes or policies), with
 *         the instance unchanged
 */
tvlqg_status tvlqg_ctrl_select_f32(tvlqg_ctrl_f32 *ctrl, const tvlqg_gains_f32 *gains);

/** @brief k, the index of the next step (0 for a NULL or not initialised instance). */
uint32_t tvlqg_ctrl_step_index_f32(const tvlqg_ctrl_f32 *ctrl);

/**
 * @brief ROM self-test of a descriptor's tables: the CRC-32 (tvlqg_crc32) of the tables it points
 *        at, in the order of the fields (each present one: Kx, Ku, k_off, Kx_inf, Ku_inf,
 *        k_off_inf, u_past, u_min, u_max, of the lengths its sizes give), against tables_crc32.
 *        The sizes are validated as init does but trusted otherwise: a generated
 *        <prefix>_tables_check compares them with its compile-time sizes first.
 * @return TVLQG_OK, TVLQG_ERR_NULL, TVLQG_ERR_CONFIG or TVLQG_ERR_CORRUPT (the CRC differs)
 */
tvlqg_status tvlqg_ctrl_tables_check_f32(const tvlqg_gains_f32 *gains);

/** @brief Double build of tvlqg_ctrl_init_f32. */
tvlqg_status tvlqg_ctrl_init_f64(tvlqg_ctrl_f64 *ctrl, const tvlqg_gains_f64 *gains,
                                 double *u_hist, const double *u_past);

/** @brief Double build of tvlqg_ctrl_step_f32. */
tvlqg_status tvlqg_ctrl_step_f64(tvlqg_ctrl_f64 *ctrl, const double *x, double *u_out);

/** @brief Double build of tvlqg_ctrl_applied_f32. */
tvlqg_status tvlqg_ctrl_applied_f64(tvlqg_ctrl_f64 *ctrl, const double *u);

/** @brief Double build of tvlqg_ctrl_track_f32. */
tvlqg_status tvlqg_ctrl_track_f64(tvlqg_ctrl_f64 *ctrl, const double *x, const double *u);

/** @brief Double build of tvlqg_ctrl_select_f32. */
tvlqg_status tvlqg_ctrl_select_f64(tvlqg_ctrl_f64 *ctrl, const tvlqg_gains_f64 *gains);

/** @brief Double build of tvlqg_ctrl_step_index_f32. */
uint32_t tvlqg_ctrl_step_index_f64(const tvlqg_ctrl_f64 *ctrl);

/** @brief Double build of tvlqg_ctrl_tables_check_f32. */
tvlqg_status tvlqg_ctrl_tables_check_f64(const tvlqg_gains_f64 *gains);

#ifdef __cplusplus
}
#endif

#endif /* TVLQG_CTRL_H */
