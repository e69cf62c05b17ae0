/**
 * @file tvlqg_sched.h
 * @brief tvlqg runtime for a sensor schedule: a Kalman predictor on the readings the offline
 *        schedule switches on, and the separated LQ input u1 = -Kc(t) xhat(t)
 *        (docs/scheduling.md; seed 001, Boel & van Schuppen, eqs. (54) and (73)).
 *
 * One call per step t = 0..steps-1: tvlqg_sched_step_f32(&s, y, mask, xhat_out, u1_out, &info)
 * folds the readings y(t) of the sensors that the schedule switches on at t *and* that arrived
 * (bit j of `mask` = sensor j's reading arrived) into xhat(t+1), and returns
 * u1(t+1) = -Kc(t+1) xhat(t+1), the input to apply next (tvlqg_sched_init_f32 returns
 * u1(0) = -Kc(0) m0). Two modes, chosen at generation:
 *
 *   TVLQG_SCHED_PRECOMPUTED   the Kalman gains of the scheduled readings are precomputed (table Kf);
 *                      no covariance at run time. If a scheduled reading is missing, the
 *                      precomputed gain no longer fits: the step uses no reading at all
 *                      (prediction only; the estimate stays unbiased, the gains of later steps
 *                      are those of the schedule) and sets TVLQG_SCHED_INFO_DEGRADED in info.
 *   TVLQG_SCHED_RUNTIME  the covariance Qf is propagated at run time with the readings that
 *                      actually arrived (eq. 25 on those rows), so a missed reading is handled
 *                      exactly; with every reading present it reproduces the offline gains.
 *
 * A missed reading is not an error: the step returns TVLQG_OK with valid outputs and says so in
 * its info word (TVLQG_SCHED_INFO_*). Readings of sensors the schedule leaves off are ignored in
 * both modes (their y entries may be anything, e.g. NaN). No heap, no globals, no libm (the LDL'
 * kernel of tvlqg_ldl.h needs no square root; finiteness is (v - v) == 0). Build with
 * -ffp-contract=off. Two scalar builds, `_f32` (float: a Cortex-M4F runs it on its
 * single-precision FPU) and `_f64` (double).
 *
 * Table layouts (row-major, flattened; n states, m inputs, p rows of y, `sensors` sensors):
 *   A          [n][n]              A[i*n + j]
 *   B          [n][m]              B[i*m + k] (NULL if m == 0)
 *   C          [p][n]              C[r*n + j]: all sensor rows, sensors in order (NULL if p == 0)
 *   row_sensor [p]                 the sensor of row r (NULL if p == 0)
 *   sched      [steps][(sensors+7)/8]  bit j%8 of byte sched[t*((sensors+7)/8) + j/8] = sensor j
 *                                      on at step t
 *   Kc         [steps][m][n]       Kc[(t*m + i)*n + j] (NULL if m == 0)
 *   precomputed: Kf  [steps][n][p]       Kf[(t*n + i)*p + r] (columns of rows that are off are 0)
 *   runtime: MQM [n][n]  M Qv M';  S [n][p]  M Qv N';  R [p][p]  N Qv N';  Q0 [n][n]
 *   m0         [n]                 the mean of x(0)
 *
 * Operation order of tvlqg_sched_step (mirrored by tvlqg.verify.golden.schedule; every sum
 * starts at 0 and adds its terms in increasing index order, one rounding per multiply and per add):
 *   1. used rows r_0 < r_1 < ... (sensor on at t and arrived; precomputed: none if one is missing);
 *      e_a = y[r_a] - (sum_j C[r_a][j] xhat_j).
 *   2. precomputed: k_i = sum_a Kf[t][i][r_a] e_a.
 *      runtime: P = Q C_r' (P_ia = sum_j Q_ij C[r_a][j]); V_ab = (sum_i C[r_a][i] P_ib) + R[r_a][r_b]
 *      (a >= b); W = Q A' (W_ij = sum_k Q_ik A_jk); G_ia = (sum_j A_ij P_ja) + S[i][r_a];
 *      tvlqg_ldl_factor of V; per state i: K_i. = G_i., then tvlqg_ldl_solve (K = G V^{-1});
 *      k_i = sum_a K_ia e_a; Q'_ij = ((sum_k A_ik W_kj) + MQM_ij) - (sum_a K_ia G_ja) for i >= j,
 *      mirrored.
 *   3. xhat'_i = ((sum_j A_ij xhat_j) + (sum_k B_ik u1_k)) + k_i.
 *   4. t = t + 1; u1_i = -(sum_j Kc[t][i][j] xhat'_j) for t < steps, else 0.
 * Statuses are those of tvlqg_status.h. On an error status the instance does not change, the
 * outputs xhat_out and u1_out (when given and the instance is initialised) are all zeros and
 * info is 0.
 */
#ifndef TVLQG_SCHED_H
#define TVLQG_SCHED_H

#include <stddef.h>
#include <stdint.h>

#include "tvlqg_status.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Schedule interface version; generated code checks it at compile time. */
#define TVLQG_SCHED_API_VERSION 2
#define TVLQG_SCHED_MAX_SENSORS 32U
#define TVLQG_SCHED_MAX_INPUTS 32U

/** Modes (tvlqg_sched_tables_*.mode). */
#define TVLQG_SCHED_PRECOMPUTED 0U
#define TVLQG_SCHED_RUNTIME 1U

/** Bits of the info word of a successful step (not errors: the outputs are valid). */
#define TVLQG_SCHED_INFO_MISSED (1U << 0)   /**< a reading the schedule switches on at t did not
                                                 arrive (its bit of mask is 0) */
#define TVLQG_SCHED_INFO_DEGRADED (1U << 1) /**< precomputed mode: so the step used no reading at all
                                                 (prediction only) */

/** Work buffer length (scalars) of the step, exact and precomputed modes. */
#define TVLQG_SCHED_WORK_RUNTIME(n, p) (3U * (n) * (p) + (p) * (p) + (p) + 2U * (n) * (n) + 2U * (n))
#define TVLQG_SCHED_WORK_PRECOMPUTED(n, p) ((p) + 2U * (n))

/** Constant tables of one scheduled estimator-controller (float build; layouts in the file
 *  doc). A pointer to an empty or unused table is NULL. */
typedef struct {
    uint32_t n;                 /**< states */
    uint32_t m;                 /**< inputs u1 (0: no control) */
    uint32_t p;                 /**< rows of y, all sensors */
    uint32_t sensors;           /**< sensors, at most TVLQG_SCHED_MAX_SENSORS */
    uint32_t steps;             /**< schedule length T */
    uint32_t mode;              /**< TVLQG_SCHED_PRECOMPUTED or TVLQG_SCHED_RUNTIME */
    const float *A;             /**< [n][n] transition */
    const float *B;             /**< [n][m] input (NULL if m == 0) */
    const float *C;             /**< [p][n] all sensor rows (NULL if p == 0) */
    const float *Kc;            /**< [steps][m][n] control gains (NULL if m == 0) */
    const float *Kf;            /**< [steps][n][p] Kalman gains (precomputed; NULL in runtime) */
    const float *MQM;           /**< [n][n] M Qv M' (runtime; NULL in precomputed) */
    const float *S;             /**< [n][p] M Qv N' (runtime; NULL in precomputed or if p == 0) */
    const float *R;             /**< [p][p] N Qv N' (runtime; NULL in precomputed or if p == 0) */
    const float *Q0;            /**< [n][n] covariance of x(0) (runtime; NULL in precomputed) */
    const float *m0;            /**< [n] mean of x(0) */
    const uint8_t *sched;       /**< [steps][(sensors+7)/8] bit j%8 of byte j/8: sensor j on */
    const uint8_t *row_sensor;  /**< [p] sensor of each row (NULL if p == 0) */
} tvlqg_sched_tables_f32;

/** Constant tables (double build); fields as in tvlqg_sched_tables_f32. */
typedef struct {
    uint32_t n, m, p, sensors, steps;
    uint32_t mode;
    const double *A;
    const double *B;
    const double *C;
    const double *Kc;
    const double *Kf;
    const double *MQM;
    const double *S;
    const double *R;
    const double *Q0;
    const double *m0;
    const uint8_t *sched;
    const uint8_t *row_sensor;
} tvlqg_sched_tables_f64;

/** Instance (float build), caller-owned, as are its buffers. Do not copy an initialised
 *  instance (its buffers may live in the enclosing generated struct). */
typedef struct {
    const tvlqg_sched_tables_f32 *tab; /**< NULL until a successful init */
    float *xhat;                       /**< [n] xhat(t) */
    float *u1;                         /**< [m] u1(t) */
    float *Q;                          /**< [n][n] Qf(t) (runtime mode; NULL in precomputed) */
    float *work;                       /**< TVLQG_SCHED_WORK_<mode>(n, p) scalars */
    uint32_t *rows;                    /**< [p] used rows of the step */
    uint32_t t;                        /**< index of the next step */
} tvlqg_sched_f32;

/** Instance (double build); fields as in tvlqg_sched_f32. */
typedef struct {
    const tvlqg_sched_tables_f64 *tab;
    double *xhat;
    double *u1;
    double *Q;
    double *work;
    uint32_t *rows;
    uint32_t t;
} tvlqg_sched_f64;

/**
 * @brief Initialise: xhat = m0, Q = Q0 (runtime mode), t = 0; validates the tables.
 * @param[out] s      instance (its tables pointer is NULL after a failure)
 * @param[in]  tab    tables, validated here
 * @param[in]  xhat   caller buffer of n scalars
 * @param[in]  u1     caller buffer of m scalars (may be NULL iff m == 0)
 * @param[in]  Q      caller buffer of n*n scalars (runtime mode; may be NULL in precomputed mode)
 * @param[in]  work   caller buffer of TVLQG_SCHED_WORK_RUNTIME(n, p) (runtime mode) or
 *                    TVLQG_SCHED_WORK_PRECOMPUTED(n, p) (precomputed mode) scalars
 * @param[in]  rows   caller buffer of p row indices (may be NULL iff p == 0)
 * @param[out] u1_out [m] u1(0) = -Kc(0) m0, the input to apply at t = 0 (may be NULL); all
 *                    zeros on an error when tab is given and m <= TVLQG_SCHED_MAX_INPUTS
 * @return TVLQG_OK, TVLQG_ERR_NULL or TVLQG_ERR_CONFIG
 */
tvlqg_status tvlqg_sched_init_f32(tvlqg_sched_f32 *s, const tvlqg_sched_tables_f32 *tab,
                                  float *xhat, float *u1, float *Q, float *work, uint32_t *rows,
                                  float *u1_out);

/**
 * @brief One step t: fold the used readings of y into xhat(t+1), then u1(t+1), advance to t+1.
 * @param[in,out] s        initialised instance
 * @param[in]     y        [p] all sensor rows at t, sensors in order (entries of sensors that
 *                         are off or did not arrive are not read; y may be NULL if no reading
 *                         is used)
 * @param[in]     mask     bit j set = sensor j's reading arrived
 * @param[out]    xhat_out [n] xhat(t+1) (may be NULL); all zeros on an error
 * @param[out]    u1_out   [m] u1(t+1), the input to apply next, 0 past the last stored gain
 *                         (may be NULL); all zeros on an error
 * @param[out]    info     TVLQG_SCHED_INFO_* bits of this step (may be NULL); 0 on an error
 * @return TVLQG_OK; TVLQG_ERR_NULL; TVLQG_ERR_NOT_INITIALIZED; TVLQG_ERR_PAST_HORIZON
 *         (t >= steps); TVLQG_ERR_MASK; TVLQG_ERR_NONFINITE_ARG (a used reading is NaN or
 *         infinite); TVLQG_ERR_SINGULAR (runtime mode); TVLQG_ERR_NONFINITE_RESULT (the new
 *         estimate, covariance or input overflowed). On an error the instance is unchanged.
 */
tvlqg_status tvlqg_sched_step_f32(tvlqg_sched_f32 *s, const float *y, uint32_t mask,
                                  float *xhat_out, float *u1_out, uint32_t *info);

/**
 * @brief Whether sensor j is on at step t.
 * @return 1 or 0 (0 outside the tables or if tab is NULL)
 */
int tvlqg_sched_is_on_f32(const tvlqg_sched_tables_f32 *tab, uint32_t t, uint32_t j);

/** @brief Double build of tvlqg_sched_init_f32. */
tvlqg_status tvlqg_sched_init_f64(tvlqg_sched_f64 *s, const tvlqg_sched_tables_f64 *tab,
                                  double *xhat, double *u1, double *Q, double *work,
                                  uint32_t *rows, double *u1_out);

/** @brief Double build of tvlqg_sched_step_f32. */
tvlqg_status tvlqg_sched_step_f64(tvlqg_sched_f64 *s, const double *y, uint32_t mask,
                                  double *xhat_out, double *u1_out, uint32_t *info);

/** @brief Double build of tvlqg_sched_is_on_f32. */
int tvlqg_sched_is_on_f64(const tvlqg_sched_tables_f64 *tab, uint32_t t, uint32_t j);

#ifdef __cplusplus
}
#endif

#endif /* TVLQG_SCHED_H */
