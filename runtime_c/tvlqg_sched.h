/**
 * @file tvlqg_sched.h
 * @brief tvlqg runtime for a sensor schedule (seed 001, Boel & van Schuppen, sections III-IV):
 *        the predictor of eq. (54) on the readings the offline schedule switches on, and the
 *        separated LQ input u1 = -Kc(t) xhat(t) (eq. 73).
 *
 * One call per step t = 0..steps-1: tvlqg_sched_update(&s, y, mask, xhat_out, u1_out) folds the
 * readings y(t) of the sensors that the schedule switches on at t *and* that arrived (bit j of
 * `mask` = sensor j's reading arrived) into xhat(t+1), and returns u1(t+1) = -Kc(t+1) xhat(t+1),
 * the input to apply next (tvlqg_sched_init returns u1(0) = -Kc(0) m0). Two modes, chosen at
 * generation:
 *
 *   TVLQG_SCHED_LEAN   the Kalman gains of the scheduled readings are precomputed (table Kf);
 *                      no covariance at run time. If a scheduled reading is missing, the
 *                      precomputed gain no longer fits: the step uses no reading at all
 *                      (prediction only; the estimate stays unbiased, the gains of later steps
 *                      are those of the schedule) and returns TVLQG_SCHED_DEGRADED.
 *   TVLQG_SCHED_EXACT  the covariance Qf is propagated at run time with the readings that
 *                      actually arrived (eq. 25 on those rows), so a missed reading is handled
 *                      exactly; with every reading present it reproduces the offline gains.
 *
 * Readings of sensors the schedule leaves off are ignored in both modes (their y entries may be
 * anything, e.g. NaN). No heap, no globals, no libm (LDL' needs no square root; finiteness is
 * (v - v) == 0). Build with -ffp-contract=off. Double precision only.
 *
 * Table layouts (row-major): A [n][n]; B [n][m]; C [p][n] (all sensor rows, sensors in order);
 * row_sensor [p] (sensor of each row); sched [steps][(sensors+7)/8] (bit j%8 of byte j/8 = sensor
 * j on at step t); Kc [steps][m][n]; lean: Kf [steps][n][p] (columns of unscheduled rows are 0);
 * exact: MQM = M Qv M' [n][n], S = M Qv N' [n][p], R = N Qv N' [p][p], Q0 [n][n]; m0 [n].
 *
 * Operation order of tvlqg_sched_update (mirrored by tvlqg.schedule.golden; every sum starts at
 * 0 and adds its terms in increasing index order, one rounding per multiply and per add):
 *   1. used rows r_0 < r_1 < ... (sensor on at t and arrived; lean: none if one is missing);
 *      e_a = y[r_a] - (sum_j C[r_a][j] xhat_j).
 *   2. lean: k_i = sum_a Kf[t][i][r_a] e_a.
 *      exact: P = Q C_r' (P_ia = sum_j Q_ij C[r_a][j]); V_ab = (sum_i C[r_a][i] P_ib) + R[r_a][r_b]
 *      (a >= b); W = Q A' (W_ij = sum_k Q_ik A_jk); G_ia = (sum_j A_ij P_ja) + S[i][r_a];
 *      LDL' of V: d_j = V_jj - sum_{k<j} (L_jk L_jk) d_k, L_ij = (V_ij - sum_{k<j} (L_ik L_jk) d_k) / d_j;
 *      per state i: z = forward(L, G_i.), z_a = z_a / d_a, K_i. = backward(L', z);
 *      k_i = sum_a K_ia e_a; Q'_ij = ((sum_k A_ik W_kj) + MQM_ij) - (sum_a K_ia G_ja) for i >= j,
 *      mirrored.
 *   3. xhat'_i = ((sum_j A_ij xhat_j) + (sum_k B_ik u1_k)) + k_i.
 *   4. t = t + 1; u1_i = -(sum_j Kc[t][i][j] xhat'_j) for t < steps, else 0.
 * On an error status nothing changes and the outputs are left untouched.
 */
#ifndef TVLQG_SCHED_H
#define TVLQG_SCHED_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define TVLQG_SCHED_API_VERSION 1
#define TVLQG_SCHED_MAX_SENSORS 32U
#define TVLQG_SCHED_MAX_INPUTS 32U

/** Work buffer length (doubles) of the exact mode; the lean mode needs n + TVLQG_SCHED_ROWS. */
#define TVLQG_SCHED_WORK_EXACT(n, p) (3U * (n) * (p) + 2U * (p) * (p) + 3U * (p) + 3U * (n) + (n) * (n) * 2U)
#define TVLQG_SCHED_WORK_LEAN(n, p) ((p) + 2U * (n))

typedef enum {
    TVLQG_SCHED_OK = 0,                 /**< outputs hold xhat(t+1) and u1(t+1); advanced */
    TVLQG_SCHED_DEGRADED = 1,           /**< lean mode: a scheduled reading was missing, the step
                                             used none (prediction only); outputs valid, advanced */
    TVLQG_SCHED_ERR_NULL = 32,          /**< a required pointer was NULL */
    TVLQG_SCHED_ERR_NOT_INITIALIZED = 33, /**< update before a successful init */
    TVLQG_SCHED_ERR_CONFIG = 34,        /**< init: inconsistent sizes, missing table, bad mode */
    TVLQG_SCHED_ERR_PAST_HORIZON = 35,  /**< update at t >= steps */
    TVLQG_SCHED_ERR_MASK = 36,          /**< mask has bits of sensors that do not exist */
    TVLQG_SCHED_ERR_NONFINITE_Y = 37,   /**< a used reading is NaN or infinite */
    TVLQG_SCHED_ERR_SINGULAR = 38,      /**< exact mode: innovation covariance not positive definite */
    TVLQG_SCHED_ERR_NONFINITE_EST = 39  /**< the new estimate, covariance or input overflowed */
} tvlqg_sched_status;

typedef enum { TVLQG_SCHED_LEAN = 0, TVLQG_SCHED_EXACT = 1 } tvlqg_sched_mode;

/** Constant tables of one scheduled estimator-controller (generated; layouts in the file doc). */
typedef struct {
    uint32_t n, m, p, sensors, steps;
    uint32_t mode;               /**< tvlqg_sched_mode */
    const double *A, *B, *C, *Kc, *Kf, *MQM, *S, *R, *Q0, *m0;
    const uint8_t *sched;
    const uint8_t *row_sensor;
} tvlqg_sched_tables;

/** Caller-owned instance; buffers: xhat [n], u1 [max(m,1)], Q [n*n] (exact), work (see macros),
 *  rows [p]. */
typedef struct {
    const tvlqg_sched_tables *tab;
    uint32_t t;
    uint32_t ready;
    double *xhat, *u1, *Q, *work;
    uint32_t *rows;
} tvlqg_sched;

/** Initialise: xhat = m0, Q = Q0, t = 0; u1_out (may be NULL when m = 0) = u1(0) = -Kc(0) m0. */
tvlqg_sched_status tvlqg_sched_init(tvlqg_sched *s, const tvlqg_sched_tables *tab, double *xhat,
                                    double *u1, double *Q, double *work, uint32_t *rows,
                                    double *u1_out);

/** One step (file doc). y [p] all sensor rows; xhat_out [n] and u1_out [m] may be NULL. */
tvlqg_sched_status tvlqg_sched_update(tvlqg_sched *s, const double *y, uint32_t mask,
                                      double *xhat_out, double *u1_out);

/** Whether sensor j is on at step t (0 outside the tables). */
int tvlqg_sched_is_on(const tvlqg_sched_tables *tab, uint32_t t, uint32_t j);

#ifdef __cplusplus
}
#endif

#endif /* TVLQG_SCHED_H */
