/**
 * @file tvlqg_est.h
 * @brief tvlqg runtime: output feedback, a one-step predictor of the state (seed 000's Lemma 2,
 *        corrected: docs/output_feedback.md) chained with the controller step of tvlqg_ctrl.h.
 *
 * The estimator is bound to its controller once, at init (tvlqg_est_init_f32(&est, &tab, &ctrl,
 * ...)); then one call per sample, tvlqg_est_step_f32(&est, z_k, u_k), applies the law to the
 * estimate xhat_k = xhat_{k|k-1} (u_k does not depend on z_k: control first), then
 * folds z_k into xhat_{k+1}. Two modes (chosen at generation):
 *
 *   TVLQG_EST_RUNTIME         the xhat-dependent gain, covariance carried at run time:
 *       S = H Sigma H' + g_var Hbar (Sigma + xhat xhat') Hbar' + e_cov,  L = C Sigma H',
 *       K = L S^{-1} (LDL' of S, tvlqg_ldl.h, no pivoting: S >= e_cov > 0),  r = z - H xhat,
 *       xhat' = C xhat + sum_i D_i u_{k-i} + w_mean + K r,
 *       a = Cbar xhat + sum_i Dbar_i u_{k-i},
 *       Sigma' = C Sigma C' - K L' + phi2 (Cbar Sigma Cbar' + a a') + a rho' + rho a' + w_cov
 *   TVLQG_EST_PRECOMPUTED  gains K_k computed offline along the closed loop (no covariance):
 *       xhat' = C xhat + sum_i D_i u_{k-i} + w_mean + K_k r
 *
 * A missing measurement (z == NULL) is the time update alone (K = 0). No heap, no globals, no
 * libm (LDL' needs no square root; finiteness is (v - v) == 0). Build with -ffp-contract=off.
 *
 * Table layouts (row-major; "per step" tables have `steps` copies if their bit is set in
 * `varying`, else one copy; step t = min(k, steps-1), i.e. the last step's data are held):
 *   C, Cbar [n][n]; D, Dbar [n_delays][n][m] (entry i multiplies u_{k-delays[i]});
 *   w_mean, rho [n]; w_cov [n][n]; phi2, g_var [1]; H, Hbar [q][n]; e_cov [q][q];
 *   K [steps][n][q] (precomputed mode; always per step); x0 [n], x0_cov [n][n] (once).
 *
 * Operation order (mirrored by the golden model tvlqg.verify.golden.estimator; every sum starts at 0
 * and adds terms in increasing index order, one rounding per multiply and per add):
 *   1. bD = sum over delays i >= 1 (increasing) of D_i u_{k-i}; bDb likewise with Dbar
 *      (runtime mode), from the controller's ring before it advances.
 *   2. runtime mode with z: P = Sigma H' ([n][q]); S_ab = sum_i H_ai P_ib (lower triangle a >= b);
 *      G = Sigma + xhat xhat' (G_ij = Sigma_ij + xhat_i xhat_j); Pb = G Hbar'; Sb = Hbar Pb;
 *      S_ab = (S_ab + g_var Sb_ab) + e_cov_ab; L = C P; tvlqg_ldl_factor of S; per state i,
 *      K_i. = L_i. then tvlqg_ldl_solve (K' = S^{-1} L' row by row).
 *   3. u_k from tvlqg_ctrl_step on xhat_k.
 *   4. delay 0: bD += D_0 u_k (and bDb += Dbar_0 u_k); r = z - H xhat (r_a = z_a - sum H_aj xhat_j).
 *   5. xhat'_i = (((sum_j C_ij xhat_j) + bD_i) + w_mean_i) + sum_a K_ia r_a.
 *   6. runtime: a_i = (sum_j Cbar_ij xhat_j) + bDb_i; for i >= j:
 *      Sigma'_ij = ((((CSC'_ij - KL'_ij) + phi2 (CbSCb'_ij + a_i a_j)) + a_i rho_j) + rho_i a_j) + w_cov_ij,
 *      CSC' = C (Sigma C') with (Sigma C')_lj = sum_m Sigma_lm C_jm; KL'_ij = sum_a K_ia L_ja;
 *      mirrored to j > i.
 * Statuses are those of tvlqg_status.h. On any error status nothing changes (estimator and
 * controller) and u_out is all zeros (when the sizes are known).
 */
#ifndef TVLQG_EST_H
#define TVLQG_EST_H

#include <stdint.h>

#include "tvlqg_ctrl.h"
#include "tvlqg_status.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Estimator interface version; generated code checks it at compile time. */
#define TVLQG_EST_API_VERSION 2

/** Estimator modes. */
#define TVLQG_EST_RUNTIME 0U
#define TVLQG_EST_PRECOMPUTED 1U

/** Bits of tvlqg_est_tables.varying: the table is stored for every step (else once). */
#define TVLQG_EST_TV_C      (1U << 0)
#define TVLQG_EST_TV_D      (1U << 1)
#define TVLQG_EST_TV_W_MEAN (1U << 2)
#define TVLQG_EST_TV_H      (1U << 3)
#define TVLQG_EST_TV_CBAR   (1U << 4)
#define TVLQG_EST_TV_DBAR   (1U << 5)
#define TVLQG_EST_TV_PHI2   (1U << 6)
#define TVLQG_EST_TV_W_COV  (1U << 7)
#define TVLQG_EST_TV_RHO    (1U << 8)
#define TVLQG_EST_TV_HBAR   (1U << 9)
#define TVLQG_EST_TV_G_VAR  (1U << 10)
#define TVLQG_EST_TV_E_COV  (1U << 11)

/** Scalars of work space the step needs (caller-owned buffer). */
#define TVLQG_EST_WORK_RUNTIME(n, q, m) (4U * (n) * (q) + (q) * (q) + (q) + 3U * (n) * (n) + 4U * (n) + (m))
#define TVLQG_EST_WORK_PRECOMPUTED(n, q, m) ((q) + 2U * (n) + (m))

/** Estimator tables (float build); const, in flash. Unused tables of a mode are NULL. */
typedef struct {
    uint32_t n, q, m, d;      /**< states, measurements, inputs, controller ring rows */
    uint32_t steps;           /**< stored steps T (>= 1) */
    uint32_t mode;            /**< TVLQG_EST_RUNTIME or TVLQG_EST_PRECOMPUTED */
    uint32_t n_delays;        /**< entries of delays[] */
    uint32_t varying;         /**< TVLQG_EST_TV_* bits */
    const uint32_t *delays;   /**< [n_delays] input delays, increasing, each <= d */
    const float *C;           /**< [n][n] per step */
    const float *D;           /**< [n_delays][n][m] per step */
    const float *w_mean;      /**< [n] per step */
    const float *H;           /**< [q][n] per step */
    const float *Cbar;        /**< [n][n] per step (runtime) */
    const float *Dbar;        /**< [n_delays][n][m] per step (runtime) */
    const float *phi2;        /**< [1] per step (runtime) */
    const float *w_cov;       /**< [n][n] per step (runtime) */
    const float *rho;         /**< [n] per step (runtime) */
    const float *Hbar;        /**< [q][n] per step (runtime) */
    const float *g_var;       /**< [1] per step (runtime) */
    const float *e_cov;       /**< [q][q] per step (runtime) */
    const float *K;           /**< [steps][n][q] (precomputed) */
    const float *x0;          /**< [n] initial estimate (the mean of x_0) */
    const float *x0_cov;      /**< [n][n] initial covariance (runtime) */
} tvlqg_est_tables_f32;

/** Estimator tables (double build); fields as in tvlqg_est_tables_f32. */
typedef struct {
    uint32_t n, q, m, d;
    uint32_t steps;
    uint32_t mode;
    uint32_t n_delays;
    uint32_t varying;
    const uint32_t *delays;
    const double *C;
    const double *D;
    const double *w_mean;
    const double *H;
    const double *Cbar;
    const double *Dbar;
    const double *phi2;
    const double *w_cov;
    const double *rho;
    const double *Hbar;
    const double *g_var;
    const double *e_cov;
    const double *K;
    const double *x0;
    const double *x0_cov;
} tvlqg_est_tables_f64;

/** Estimator instance (float build), caller-owned; buffers are caller-owned too. Do not copy an
 *  initialised instance (it points to its controller); initialise each copy instead. */
typedef struct {
    const tvlqg_est_tables_f32 *tab; /**< NULL until a successful init */
    tvlqg_ctrl_f32 *ctrl;            /**< the controller bound at init */
    float *xhat;                     /**< [n] xhat_k */
    float *Sigma;                    /**< [n][n] Sigma_k (runtime mode; NULL in precomputed) */
    float *work;                     /**< TVLQG_EST_WORK_* scalars */
    uint32_t k;                      /**< next step */
} tvlqg_est_f32;

/** Estimator instance (double build). */
typedef struct {
    const tvlqg_est_tables_f64 *tab;
    tvlqg_ctrl_f64 *ctrl;
    double *xhat;
    double *Sigma;
    double *work;
    uint32_t k;
} tvlqg_est_f64;

/**
 * @brief Initialise: xhat = x0, Sigma = x0_cov (runtime mode), k = 0; validates the tables and binds
 *        the controller whose law the steps apply.
 * @param[out]    est   instance (tab set to NULL on failure)
 * @param[in]     tab   estimator tables
 * @param[in,out] ctrl  initialised controller of the same n, m, d, at step 0; the estimator
 *                      steps it (do not step it yourself in between)
 * @param[in]     xhat  caller buffer of n scalars
 * @param[in]     Sigma caller buffer of n*n scalars (runtime mode; may be NULL in precomputed mode)
 * @param[in]     work  caller buffer of TVLQG_EST_WORK_RUNTIME/PRECOMPUTED(n, q, m) scalars
 * @return TVLQG_OK; TVLQG_ERR_NULL; TVLQG_ERR_CONFIG (tables); TVLQG_ERR_NOT_INITIALIZED (ctrl
 *         not initialised); TVLQG_ERR_MISMATCH (ctrl of other sizes or not at step 0)
 */
tvlqg_status tvlqg_est_init_f32(tvlqg_est_f32 *est, const tvlqg_est_tables_f32 *tab,
                                tvlqg_ctrl_f32 *ctrl, float *xhat, float *Sigma, float *work);

/**
 * @brief One sample: u_out = u_k (the bound controller's law on xhat_k), then xhat_{k+1} from z_k.
 * @param[in,out] est    initialised estimator (its controller advances with it)
 * @param[in]     z      [q] measurement z_k, or NULL if the sample is missing
 * @param[out]    u_out  [m] input u_k; all zeros on any error (once est is initialised)
 * @return TVLQG_OK or an error status (TVLQG_ERR_NONFINITE_ARG: z has a NaN or infinite entry;
 *         TVLQG_ERR_SINGULAR; TVLQG_ERR_NONFINITE_RESULT: the new estimate or covariance
 *         overflowed; TVLQG_ERR_MISMATCH: the controller was stepped or re-initialised apart;
 *         the controller's own statuses); on error neither instance changes
 */
tvlqg_status tvlqg_est_step_f32(tvlqg_est_f32 *est, const float *z, float *u_out);

/** @brief Double build of tvlqg_est_init_f32. */
tvlqg_status tvlqg_est_init_f64(tvlqg_est_f64 *est, const tvlqg_est_tables_f64 *tab,
                                tvlqg_ctrl_f64 *ctrl, double *xhat, double *Sigma, double *work);

/** @brief Double build of tvlqg_est_step_f32. */
tvlqg_status tvlqg_est_step_f64(tvlqg_est_f64 *est, const double *z, double *u_out);

#ifdef __cplusplus
}
#endif

#endif /* TVLQG_EST_H */
