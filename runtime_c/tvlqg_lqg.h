/**
 * @file tvlqg_lqg.h
 * @brief tvlqg runtime: scheduled output-feedback LQG with input delays. One instance
 *        holds the ring of the last d inputs, the estimate, the step counter (and, in the
 *        runtime mode, the covariance); it reads const tables: the sensor schedule (one bit per
 *        sensor and step), the estimator gains or noise model, the gains of the optimal
 *        delay-compensating law and the plant (A, the B_i of the delays used, w_mean).
 *
 * Plant x_{k+1} = (A_k + nu_k Abar_k) x_k + sum_i (B_{i,k} + nu_k Bbar_{i,k}) u_{k-i} + w_k,
 * sensor j: y_j = (C_j + g_j Cbar_j) x + v_j (E nu = 0, E nu^2 = phi2_k, Cov(nu, w) = rho_k,
 * Var g_j = g_var_j, Cov(w_k, v_{j,k}) = wv_cov_j; the multiplicative and correlated parts are the
 * runtime mode's, the precomputed mode's gains hold them). One call
 * per step k: tvlqg_lqg_step_f32(&s, y, valid, u_out, &info). The law on the estimate
 *     u_k = -(Kx_k xhat + sum_{j=0..d-1} Ku_k[j] u_{k-d+j} + k_off_k)
 * uses the estimate of the information pattern chosen by the tables (`information`):
 *   TVLQG_LQG_MEASURE_FIRST  y_k is read before u_k: correct xhat_{k|k-1} with the used readings
 *       (xhat_{k|k} = xhat + K_k (y - C_s xhat)), u_k on xhat_{k|k}, then predict
 *       xhat_{k+1|k} = A xhat_{k|k} + sum_i B_i u_{k-i} + w_mean (ring before the push; B_0 u_k).
 *   TVLQG_LQG_CONTROL_FIRST  u_k on xhat_{k|k-1} (seeds' pattern), then the predictor form
 *       xhat_{k+1|k} = A xhat + sum_i B_i u_{k-i} + w_mean + L_k (y - C_s xhat).
 * then u_k is pushed into the ring. A reading of sensor j is *used* at step k when j is on in
 * the schedule at k, its bit of `valid` is set, all its q_j values are finite and the gate keeps
 * it; a scheduled reading that is not used is *missing* (a NaN/Inf reading or an outlier counts
 * as missing): not an error, the step succeeds and says so in its info word (TVLQG_LQG_INFO_*).
 * Readings of sensors that are off are never read. Two modes (the tables' `mode`):
 *   TVLQG_LQG_PRECOMPUTED  gains K_k (measure first) / L_k (control first) computed offline for
 *       the schedule, stored compactly: only the q_k columns of the sensors on at k (one flat
 *       array K, step k at K[K_off[k]], [n][q_k] row-major, columns in sensor order). A missing
 *       reading degrades the step: its columns are skipped and the other sensors' columns of
 *       the joint gain are used as they are (unbiased, not optimal for that step; later steps
 *       use the schedule's gains) and info has TVLQG_LQG_INFO_DEGRADED.
 *   TVLQG_LQG_RUNTIME  the covariance P = P_{k|k-1} propagated at run time with the used rows
 *       only, so a missing reading is handled exactly (seed 000's Lemma 2, corrected, for several
 *       sensors and both patterns; additive noise: the Kalman filter):
 *       Pc = P C_r', S = C_r Pc + V_r + blockdiag_j g_var_j Cbar_j (P + xhat xhat') Cbar_j'
 *       (LDL', tvlqg_ldl.h; j over the used sensors, xhat = xhat_{k|k-1});
 *       measure first: K = Pc S^{-1}, P_f = P - K Pc', P' = A P_f A' + W + Q_nu(xf, P_f);
 *       control first: G = A Pc + M_r, L = G S^{-1}, P' = A P A' + W + Q_nu(xhat, P) - L G';
 *       Q_nu(x, X) = phi2 (Abar X Abar' + a a') + a rho' + rho a', a = Abar x + sum_i Bbar_i
 *       u_{k-i} (M_r: the wv_cov columns of the used rows, control first only). Without
 *       multiplicative or correlated noise those tables are NULL and the terms are not formed.
 * A scheduled, valid, finite reading can still be dropped by the tables' innovation gate (gate
 * != NULL, threshold gate[j] > 0): its normalized innovation squared
 *   NIS_j = e_j' S_j^{-1} e_j,   e_j = y_j - C_j xhat,
 *   S_j = C_j P C_j' + V_j [+ g_var_j Cbar_j (P + xhat xhat') Cbar_j']
 * (runtime mode: from the instance's P; precomputed mode: S_j^{-1} of the design stored per step)
 * above gate[j] (the chi-square quantile with q_j degrees of freedom, computed offline) makes it
 * an outlier: counted as missing (TVLQG_LQG_INFO_OUTLIER | MISSED [| DEGRADED]).
 *
 * No latch-up: an estimate that is not finite or beyond the tables' bound (|xhat_i| > x_bound_i)
 * is never kept. A corrected estimate out of range drops the step's correction (as if no reading
 * had been used); a prediction out of range, a non-finite covariance or an estimate found out of
 * range at the step's entry restarts from the prior (xhat = x0, P = P0); each sets
 * TVLQG_LQG_INFO_RESET. Time never slips: every step on a valid instance advances k and pushes
 * the input it output into the ring, also when it returns an error: then u_k is the fallback input
 * (tables.on_error: zero or the last applied, clamped), the estimate is predicted with it and no
 * reading (P' = A P A' + W [+ Q_nu(xhat, P) with the fallback input in a]) and info has
 * TVLQG_LQG_INFO_FALLBACK. Only a NULL, never initialised or corrupted instance (magic word, check
 * word of its pointers, ring head and the tables' modes are verified at the entry) is refused
 * without any change.
 *
 * Past the horizon (k >= steps): policy TVLQG_LQG_PAST_ERROR returns TVLQG_ERR_PAST_HORIZON with
 * the fallback (the fallback input pushed, k advances, the estimate is not propagated: no plant data;
 * tvlqg_lqg_sensors_next returns 0); TVLQG_LQG_PAST_HOLD uses the data of step steps-1 (schedule
 * included) and sets TVLQG_LQG_INFO_HOLD.
 *
 * Periodic tables (API 5, past_horizon = TVLQG_LQG_PAST_PERIODIC; an infinite-horizon spec): the
 * tables describe one period of T = steps = P steps of a periodic schedule that runs for ever:
 * every per-step table (sched, K_off/K, S_off/S_inv, the tables marked per step when their bit
 * of `varying` is set) has P entries and step k reads entry t = phase, the instance's table index:
 * phase = 0 after init, phase = (phase + 1) mod P after every step (it wraps, so it stays right
 * past 2^32 steps while k, the step index, saturates). There is no horizon: the step never
 * returns TVLQG_ERR_PAST_HORIZON and never sets TVLQG_LQG_INFO_HOLD. The law is the stationary
 * one, stored once: Kx [1][m][n], Ku [1][d][m][m], k_off [1][m], read at t = 0 whatever the
 * phase. Precomputed mode: K holds the P-periodic Kalman gains of the schedule's periodic
 * covariance; runtime mode: P0 [P][n][n] holds the periodic covariance P_{k|k-1} of each phase,
 * init sets P = P0[0], and a reset to the prior (xhat = x0, P = P0) takes the P0 of the phase
 * of the step it starts (the entry check: P0[phase]; a reset of the prediction: P0[(phase+1)
 * mod P]). Every guard of the other policies applies unchanged; the entry also checks
 * phase < steps (phase = 0 for the other policies).
 *
 * Finite tables with past_horizon = TVLQG_LQG_PAST_STATIONARY (API 5) carry in `stationary` the
 * periodic tables of the same plant (its last step's data held) and sensors read as an infinite
 * horizon (the same n, m, d, sensors, sensor rows, mode and pattern: init checks both and
 * refuses a mismatch with TVLQG_ERR_CONFIG): the step that takes k to steps hands the instance
 * over to them (its tables pointer becomes `stationary`, phase 0, the check word renewed); from
 * then on it is an instance of the periodic tables (estimate, covariance, ring, k and the last
 * applied input carry on), so it never reaches PAST_HORIZON. Init starts again from the finite
 * tables.
 *
 * No heap, no globals, no libm; finiteness from the exponent bits (tvlqg_lqg_guard.h, which
 * refuses -ffast-math / -ffinite-math-only builds). Build with -ffp-contract=off.
 *
 * Table layouts (row-major; T = steps; a table marked "per step" has T copies if its bit is set
 * in `varying`, else one, and step k reads copy min(k, T-1) or 0; q = rows of all sensors):
 *   sched      [T][(sensors+7)/8]  bit j%8 of byte [k][j/8]: sensor j on at step k
 *   sensor_row [sensors+1]         first row of sensor j in y and C; sensor_row[sensors] = q
 *   delays     [n_delays]          the input delays that occur, increasing, each <= d
 *   Kx [T][m][n]; Ku [T][d][m][m] (Ku[k][j] multiplies u_{k-d+j}; NULL if d = 0);
 *   k_off [T][m] (NULL: zero)
 *   A [n][n] per step; B [n_delays][n][m] per step (entry s multiplies u_{k-delays[s]});
 *   w_mean [n] per step (NULL: zero); C [q][n]; x0 [n]; u_past [d][m] (row 0 = u_{-d})
 *   precomputed: K_off [T+1] (K_off[k+1] - K_off[k] = n q_k), K [K_off[T]]
 *   runtime:     v_cov: the blocks [q_j][q_j] of the sensors in order (sum q_j^2 values);
 *                W [n][n] per step; P0 [n][n]
 *   runtime, multiplicative plant noise (API 4; all NULL without): Abar [n][n] per step,
 *                Bbar [n_delays][n][m] per step (entry s multiplies u_{k-delays[s]}; NULL if
 *                n_delays = 0), phi2 [1] per step, rho [n] per step (NULL: zero)
 *   runtime, multiplicative sensor noise (both NULL without): Cbar [q][n] (rows of a sensor
 *                without it zero), g_var [sensors] (0: that sensor's term is not formed)
 *   runtime, control first, correlated noise (NULL without): wv_cov [n][q], entry [i][r] =
 *                Cov(w_{k,i}, v_k[r]) (r a row of y)
 *   x_bound [n], u_bound [m]: |xhat_i| and |u_past_i| allowed (NULL: finiteness only)
 *   gate [sensors]: NIS thresholds, 0 = that sensor is not gated (NULL: no gate)
 *   precomputed with a gate: S_off [T+1], S_inv [S_off[T]]: step k's S_j^{-1} of the gated
 *                sensors on at k, in sensor order, each the packed lower triangle
 *                (entry (a, b), a >= b, at a (a + 1) / 2 + b; q_j (q_j + 1) / 2 values)
 *
 * Operation order (mirrored by tvlqg.verify.golden.lqg; every sum starts at 0 and adds terms in
 * increasing index order, one rounding per multiply and per add):
 *   0. entry: xhat (and P) finite and |xhat_i| <= x_bound_i, else xhat = x0, P = P0 (RESET).
 *   1. t = min(k, T-1) (periodic: t = phase; the law's tables at 0); candidate rows r_0 < r_1 < ... of the sensors on, valid and finite
 *      (precomputed: column c_a of row r_a among the columns of the sensors on at t);
 *      e_a = y[r_a] - (sum_j C[r_a][j] xhat_j).
 *   1b. gate, per candidate sensor j with gate[j] > 0 (rows a of j, local index 0..q_j-1):
 *      precomputed: NIS = sum_a e_a (sum_b Si_ab e_b) with Si = S_inv's block;
 *      runtime: Pc_ia = sum_l P_il C[r_a][l]; S_ab = (sum_i C[r_a][i] Pc_ib) [+ g_var_j Sb_ab]
 *      + V_j[a][b] (a >= b), Sb as in step 2 for the rows of j;
 *      tvlqg_ldl_factor (failure: TVLQG_ERR_SINGULAR), x = e_j, tvlqg_ldl_solve, NIS = sum_a e_a x_a.
 *      NIS <= gate[j] keeps the sensor; the kept rows keep their order (and e_a its value).
 *   2. runtime mode with q_r > 0 rows: Pc_ia = sum_j P_ij C[r_a][j]; S_ab = sum_i C[r_a][i] Pc_ib
 *      (a >= b); with Cbar: Xg_il = P_il + xhat_i xhat_l, Pb_ia = sum_l Xg_il Cbar[r_a][l];
 *      then where rows a, b belong to the same sensor j: S_ab = S_ab + g_var_j Sb_ab (Cbar and
 *      g_var_j != 0 only; Sb_ab = sum_i Cbar[r_a][i] Pb_ib), then S_ab = S_ab + V_j[.][.];
 *      control first: G_ia = sum_j A_ij Pc_ja [then + wv_cov[i][r_a]]; tvlqg_ldl_factor of S;
 *      per state i: K_i. = Pc_i. (measure first) or G_i. (control first), then tvlqg_ldl_solve.
 *   3. measure first: xf_i = xhat_i + (sum_a K_i,a e_a) (xf = xhat if no row is used); any xf_i
 *      out of range: xf = xhat and no row is used (RESET);
 *      runtime: Pf_ij = P_ij - (sum_a K_ia Pc_ja) for i >= j, mirrored (Pf = P if none).
 *      control first: xf = xhat.
 *   4. u_i = -(((sum_j Kx[t][i][j] xf_j) + sum_{j,b} Ku[t][j][i][b] ring_j[b]) + k_off[t][i])
 *      (one accumulator; ring_j = physical row (head + j) mod d = u_{k-d+j}; k_off added if
 *      present). Any u_i not finite: TVLQG_ERR_NONFINITE_RESULT (fallback).
 *   5. bu_i = sum over delays s (increasing), b: B[s][i][b] u_{k-delays[s]}[b] (one
 *      accumulator; delay 0 is u_k, delay i >= 1 the ring row (head + d - i) mod d);
 *      xn_i = ((sum_j A_ij xf_j) + bu_i) [+ w_mean_i] [control first with rows: + sum_a K_ia e_a].
 *      With Abar: a_i = (sum_j Abar_ij xf_j) + bbu_i, bbu_i as bu_i with Bbar (same order).
 *      Control first with rows and any xn_i out of range: xn again without the rows (RESET);
 *      still (or else) out of range: xn = x0, P' = P0 (RESET), step 6 skipped.
 *   6. runtime: T1_lj = sum_c X_lc A_jc with X = Pf (measure first) or P (control first);
 *      Pn_ij = (sum_l A_il T1_lj) + W_ij; with Abar (T1 then reused: T1_lj = sum_c X_lc
 *      Abar_jc): Pn_ij = Pn_ij + phi2 ((sum_l Abar_il T1_lj) + a_i a_j), with rho then
 *      Pn_ij = Pn_ij + a_i rho_j, Pn_ij = Pn_ij + rho_i a_j; control first with rows:
 *      Pn_ij = Pn_ij - sum_a K_ia G_ja; for i >= j, mirrored. Any Pn_ij not finite: xn = x0,
 *      Pn = P0 (RESET).
 *   7. commit: xhat = xn, P = Pn, u_k over the ring's oldest row, head = (head + 1) mod d,
 *      k += 1 (saturating), periodic: phase = (phase + 1) mod steps.
 *   Fallback (an error status on a valid instance): u = the fallback input; xn (and a) from
 *   step 5 with xf = xhat, that u_k
 *   and no rows, Pn from step 6 with X = P and no rows (out of range or not finite: x0, P0);
 *   TVLQG_ERR_SINGULAR restarts from the prior directly (xn = x0, Pn = P0); then step 7.
 * Statuses are those of tvlqg_status.h. u_out is the fallback input on every error status once
 * the instance's sizes are known (a NULL, never initialised or corrupted instance: not written).
 *
 * Work buffer (runtime): e [q], xf [n], xn [n], u [m], last [m], Pc [n][q], S [q][q], K [n][q],
 * G [n][q], T1, Pf, Pn [n][n]; the multiplicative terms reuse them (Xg in T1, Pb in K before the
 * solve or in G in the gate, a over Pc from step 5 on), so the size is API 3's.
 *
 * Actuator limits (API 3; tables u_min, u_max, NULL: none, +-Inf: no bound on that side): step
 * 4b clamps every u_i of the law, u_i = min(max(u_i, u_min_i), u_max_i) (exact: no rounding;
 * info TVLQG_LQG_INFO_CLAMPED if one moved), before steps 5-7, so the prediction and the ring
 * use the clamped input. The fallback input (on_error) is zero or the last applied input (the
 * work buffer keeps it: after init u_{-1}, zero clamped if d = 0), clamped; it is output,
 * predicted with and pushed. init and init_with refuse u_past outside the limits (tables':
 * TVLQG_ERR_CONFIG; caller's: TVLQG_ERR_LIMITS). tvlqg_lqg_applied replaces the input just
 * pushed by the one really applied, tvlqg_lqg_track runs a step with an input chosen outside.
 */
#ifndef TVLQG_LQG_H
#define TVLQG_LQG_H

#include <stddef.h>
#include <stdint.h>

#include "tvlqg_lqg_guard.h"
#include "tvlqg_status.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Interface version; generated code checks it at compile time. */
#define TVLQG_LQG_API_VERSION 5
#define TVLQG_LQG_MAX_SENSORS 32U
#define TVLQG_LQG_MAX_INPUTS 32U

/** Modes (tables.mode): the words "precomputed" and "runtime". */
#define TVLQG_LQG_PRECOMPUTED 0U
#define TVLQG_LQG_RUNTIME 1U

/** Information patterns (tables.information). */
#define TVLQG_LQG_MEASURE_FIRST 0U
#define TVLQG_LQG_CONTROL_FIRST 1U

/** Past-horizon policies (tables.past_horizon). */
#define TVLQG_LQG_PAST_ERROR 0U
#define TVLQG_LQG_PAST_HOLD 1U
#define TVLQG_LQG_PAST_PERIODIC 2U /**< the tables are one period, looped for ever (API 5) */
#define TVLQG_LQG_PAST_STATIONARY 3U /**< past the horizon, the periodic tables of `stationary` */

/** The input a failed step outputs and pushes (tables.on_error: the spec's [actuator]). */
#define TVLQG_LQG_ON_ERROR_ZERO 0U /**< zero, clamped to the limits */
#define TVLQG_LQG_ON_ERROR_HOLD 1U /**< the last applied input, clamped to the limits */

/** Bits of tables.varying: the table is stored for every step (else once). */
#define TVLQG_LQG_TV_A      (1U << 0)
#define TVLQG_LQG_TV_B      (1U << 1)
#define TVLQG_LQG_TV_W_MEAN (1U << 2)
#define TVLQG_LQG_TV_W      (1U << 3)
#define TVLQG_LQG_TV_ABAR   (1U << 4)
#define TVLQG_LQG_TV_BBAR   (1U << 5)
#define TVLQG_LQG_TV_PHI2   (1U << 6)
#define TVLQG_LQG_TV_RHO    (1U << 7)

/** Bits of the info word of a successful step (not errors: u_out is valid). */
#define TVLQG_LQG_INFO_MISSED    (1U << 0) /**< a scheduled reading was not used */
#define TVLQG_LQG_INFO_DEGRADED  (1U << 1) /**< precomputed mode: so its gain columns were skipped */
#define TVLQG_LQG_INFO_NONFINITE (1U << 2) /**< a scheduled, valid reading had a NaN/Inf value */
#define TVLQG_LQG_INFO_HOLD      (1U << 3) /**< past the horizon, the last step's data were used */
#define TVLQG_LQG_INFO_OUTLIER   (1U << 4) /**< the gate dropped a reading (counted as missed) */
#define TVLQG_LQG_INFO_RESET     (1U << 5) /**< an estimate out of range or not finite was reset
                                                (correction dropped, or the prior x0, P0) */
#define TVLQG_LQG_INFO_FALLBACK  (1U << 6) /**< with an error status: the fallback input (zero or
                                                held, clamped) was output and pushed, the
                                                estimate predicted without readings */
#define TVLQG_LQG_INFO_CLAMPED   (1U << 7) /**< an entry of the law's u_k was beyond its limit
                                                (u_out and the ring hold the clamped value) */

/** Initial value (and final XOR) of the CRC-32 register of tvlqg_lqg_crc32_f32/_f64. */
#define TVLQG_LQG_CRC32_INIT 0xFFFFFFFFUL

/** Value of the instance's magic word after a successful init (0 after a failed one). */
#define TVLQG_LQG_MAGIC 0x6C716732UL

/** Work buffer length (scalars) of the step; q = rows of all sensors. */
#define TVLQG_LQG_WORK_PRECOMPUTED(n, q, m) ((q) + 2U * (n) + 2U * (m))
#define TVLQG_LQG_WORK_RUNTIME(n, q, m) \
    ((q) + 3U * (n) * (q) + (q) * (q) + 3U * (n) * (n) + 2U * (n) + 2U * (m))
/** Index buffer length (uint32_t) of the step: rows and gain columns of the used readings. */
#define TVLQG_LQG_INDEX(q) (2U * (q))

/** Constant tables (float build); layouts in the file doc. Unused or empty tables are NULL. */
typedef struct tvlqg_lqg_tables_f32 {
    uint32_t n, m, d;            /**< states, inputs, ring rows (largest delay) */
    uint32_t sensors, rows;      /**< sensors (<= 32), rows of y (all sensors) */
    uint32_t steps;              /**< stored steps T = N+1 (>= 1); periodic: the period P */
    uint32_t mode;               /**< TVLQG_LQG_PRECOMPUTED or TVLQG_LQG_RUNTIME */
    uint32_t information;        /**< TVLQG_LQG_MEASURE_FIRST or TVLQG_LQG_CONTROL_FIRST */
    uint32_t past_horizon;       /**< TVLQG_LQG_PAST_ERROR, _HOLD or _PERIODIC */
    uint32_t n_delays;           /**< entries of delays[] */
    uint32_t varying;            /**< TVLQG_LQG_TV_* bits */
    const uint8_t *sched;        /**< [T][(sensors+7)/8] */
    const uint16_t *sensor_row;  /**< [sensors+1] */
    const uint32_t *delays;      /**< [n_delays] */
    const float *Kx;             /**< [T][m][n] */
    const float *Ku;             /**< [T][d][m][m] (NULL if d = 0) */
    const float *k_off;          /**< [T][m] (NULL: zero) */
    const float *A;              /**< [n][n] per step */
    const float *B;              /**< [n_delays][n][m] per step */
    const float *w_mean;         /**< [n] per step (NULL: zero) */
    const float *C;              /**< [rows][n] */
    const float *x0;             /**< [n] initial estimate */
    const float *u_past;         /**< [d][m] initial ring (NULL if d = 0) */
    const uint32_t *K_off;       /**< [T+1] (precomputed) */
    const float *K;              /**< [K_off[T]] gains (precomputed) */
    const float *v_cov;          /**< sensor noise blocks (runtime) */
    const float *W;              /**< [n][n] per step (runtime) */
    const float *P0;             /**< [n][n] initial covariance (runtime; periodic: [T][n][n]) */
    const float *x_bound;        /**< [n] largest |xhat_i| kept (NULL: finiteness only) */
    const float *u_bound;        /**< [m] largest |u_past_i| accepted by init (NULL: finite) */
    const float *gate;           /**< [sensors] NIS thresholds, 0 = not gated (NULL: no gate) */
    const uint32_t *S_off;       /**< [T+1] (precomputed with a gate) */
    const float *S_inv;          /**< [S_off[T]] packed S_j^{-1} blocks (precomputed, gate) */
    const float *u_min;          /**< [m] lower input limits (clamp; -Inf: none), NULL: none */
    const float *u_max;          /**< [m] upper input limits (clamp; +Inf: none), NULL: none */
    uint32_t on_error;           /**< TVLQG_LQG_ON_ERROR_ZERO or TVLQG_LQG_ON_ERROR_HOLD */
    const float *Abar;           /**< [n][n] per step (runtime, multiplicative; NULL: none) */
    const float *Bbar;           /**< [n_delays][n][m] per step (with Abar; NULL if no delay) */
    const float *phi2;           /**< [1] per step: E[nu_k^2] (with Abar) */
    const float *rho;            /**< [n] per step: Cov(nu_k, w_k) (with Abar; NULL: zero) */
    const float *Cbar;           /**< [rows][n] sensor multiplicative part (runtime; NULL: none) */
    const float *g_var;          /**< [sensors] Var g_j (with Cbar) */
    const float *wv_cov;         /**< [n][rows] Cov(w_k, v_k) (runtime, control first; NULL: 0) */
    const struct tvlqg_lqg_tables_f32 *stationary; /**< TVLQG_LQG_PAST_STATIONARY: the periodic
                                                        tables past the horizon (else NULL) */
} tvlqg_lqg_tables_f32;

/** Constant tables (double build); fields as in tvlqg_lqg_tables_f32. */
typedef struct tvlqg_lqg_tables_f64 {
    uint32_t n, m, d;
    uint32_t sensors, rows;
    uint32_t steps;
    uint32_t mode;
    uint32_t information;
    uint32_t past_horizon;
    uint32_t n_delays;
    uint32_t varying;
    const uint8_t *sched;
    const uint16_t *sensor_row;
    const uint32_t *delays;
    const double *Kx;
    const double *Ku;
    const double *k_off;
    const double *A;
    const double *B;
    const double *w_mean;
    const double *C;
    const double *x0;
    const double *u_past;
    const uint32_t *K_off;
    const double *K;
    const double *v_cov;
    const double *W;
    const double *P0;
    const double *x_bound;
    const double *u_bound;
    const double *gate;
    const uint32_t *S_off;
    const double *S_inv;
    const double *u_min;
    const double *u_max;
    uint32_t on_error;
    const double *Abar;
    const double *Bbar;
    const double *phi2;
    const double *rho;
    const double *Cbar;
    const double *g_var;
    const double *wv_cov;
    const struct tvlqg_lqg_tables_f64 *stationary;
} tvlqg_lqg_tables_f64;

/** Instance (float build), caller-owned, as are its buffers. Do not copy an initialised
 *  instance (its buffers may live in the enclosing generated struct; the check word covers the
 *  pointers). */
typedef struct {
    const tvlqg_lqg_tables_f32 *tab; /**< NULL until a successful init */
    float *u_hist;                   /**< [d][m] ring (NULL if d = 0) */
    float *xhat;                     /**< [n] xhat_{k|k-1} */
    float *P;                        /**< [n][n] P_{k|k-1} (runtime mode; NULL in precomputed) */
    float *work;                     /**< TVLQG_LQG_WORK_*(n, rows, m) scalars */
    uint32_t *idx;                   /**< TVLQG_LQG_INDEX(rows) indices */
    uint32_t head;                   /**< ring row of the oldest input u_{k-d} */
    uint32_t k;                      /**< index of the next step (saturates at UINT32_MAX) */
    uint32_t phase;                  /**< table index of the next step (periodic: k mod T,
                                          wrapping; else 0) */
    uint32_t magic;                  /**< TVLQG_LQG_MAGIC after a successful init */
    uint32_t seal;                   /**< check word of tab and the buffer pointers */
} tvlqg_lqg_f32;

/** Instance (double build); fields as in tvlqg_lqg_f32. */
typedef struct {
    const tvlqg_lqg_tables_f64 *tab;
    double *u_hist;
    double *xhat;
    double *P;
    double *work;
    uint32_t *idx;
    uint32_t head;
    uint32_t k;
    uint32_t phase;
    uint32_t magic;
    uint32_t seal;
} tvlqg_lqg_f64;

/**
 * @brief Initialise: xhat = x0, P = P0 (runtime mode), ring = u_past, k = 0; validates the tables
 *        (sizes, modes, delays, sensor rows, schedule bits, gain and gate offsets; x0, u_past,
 *        P0, the bounds and the gate thresholds finite, x0 and u_past within their bounds).
 * @param[out] s      instance (magic 0 and tables pointer NULL after a failure)
 * @param[in]  tab    tables
 * @param[in]  u_hist caller buffer of d*m scalars (may be NULL iff d == 0)
 * @param[in]  xhat   caller buffer of n scalars
 * @param[in]  P      caller buffer of n*n scalars (runtime mode; may be NULL in precomputed)
 * @param[in]  work   caller buffer of TVLQG_LQG_WORK_PRECOMPUTED/RUNTIME(n, rows, m) scalars
 * @param[in]  idx    caller buffer of TVLQG_LQG_INDEX(rows) indices
 * @return TVLQG_OK, TVLQG_ERR_NULL or TVLQG_ERR_CONFIG
 */
tvlqg_status tvlqg_lqg_init_f32(tvlqg_lqg_f32 *s, const tvlqg_lqg_tables_f32 *tab,
                                float *u_hist, float *xhat, float *P, float *work,
                                uint32_t *idx);

/**
 * @brief tvlqg_lqg_init_f32 from another start: the initial estimate x0 [n] and the inputs
 *        u_past [d][m] (row 0 = u_{-d}) given by the caller (NULL: the tables').
 * @return as tvlqg_lqg_init_f32, and TVLQG_ERR_NONFINITE_ARG (a NaN or infinite entry of x0 or
 *         u_past) or TVLQG_ERR_RANGE (|x0_i| > x_bound_i or |u_past_i| > u_bound_i); after
 *         any error the instance is not initialised
 */
tvlqg_status tvlqg_lqg_init_with_f32(tvlqg_lqg_f32 *s, const tvlqg_lqg_tables_f32 *tab,
                                     float *u_hist, float *xhat, float *P, float *work,
                                     uint32_t *idx, const float *x0, const float *u_past);

/**
 * @brief One step k: the used readings into the estimate, u_k, the prediction, the ring push.
 * @param[in,out] s      initialised instance
 * @param[in]     y      [rows] all sensor rows at k, sensors in order (rows of sensors that are
 *                       off or not valid are not read; may be NULL if no reading is valid)
 * @param[in]     valid  bit j set = sensor j's reading arrived
 * @param[out]    u_out  [m] u_k; all zeros on an error
 * @param[out]    info   TVLQG_LQG_INFO_* bits of the step (may be NULL)
 * @return TVLQG_OK; or, with the fallback (the fallback input pushed, k advances, info FALLBACK):
 *         TVLQG_ERR_NULL (u_out NULL, or y NULL while a reading is valid), TVLQG_ERR_MASK (bits
 *         of sensors that do not exist), TVLQG_ERR_PAST_HORIZON, TVLQG_ERR_SINGULAR (runtime),
 *         TVLQG_ERR_NONFINITE_RESULT (u overflowed); or, with no change at all: TVLQG_ERR_NULL
 *         (s NULL), TVLQG_ERR_NOT_INITIALIZED (magic word), TVLQG_ERR_CORRUPT.
 */
tvlqg_status tvlqg_lqg_step_f32(tvlqg_lqg_f32 *s, const float *y, uint32_t valid,
                                float *u_out, uint32_t *info);

/**
 * @brief The actuator really applied u (after external limits, a rate limiter, ...): it
 *        replaces the input last pushed (u_{k-1}; after init, u_{-1}) in the ring and as the
 *        last applied input (on_error "hold"), recorded as given, not clamped. If the plant has
 *        a delay-0 input and the last step predicted the estimate with plant data, the
 *        prediction is corrected: xhat_i = xhat_i + (sum_b B_0[i][b] (u_b - u_pushed_b)) (one
 *        accumulator, u_b - u_pushed_b rounded once, B_0 of step min(k-1, T-1), periodic: of the
 *        last step's phase (phase + T - 1) mod T); also after a
 *        reset of that step. P is not corrected (with Bbar_0 it keeps the pushed input's
 *        a-term). Call it before the next step.
 * @return TVLQG_OK; TVLQG_ERR_NULL, TVLQG_ERR_NOT_INITIALIZED, TVLQG_ERR_CORRUPT or
 *         TVLQG_ERR_NONFINITE_ARG (a NaN/Inf entry of u) with the instance unchanged
 */
tvlqg_status tvlqg_lqg_applied_f32(tvlqg_lqg_f32 *s, const float *u);

/**
 * @brief A step whose input u was chosen outside the law (manual mode, start-up, bumpless
 *        transfer): steps 0-3 with the readings y, valid as tvlqg_lqg_step, then u_k = u (as
 *        given, not clamped) instead of the law, predicted with and pushed (steps 5-7).
 * @return as tvlqg_lqg_step; a NULL u (TVLQG_ERR_NULL) or a NaN/Inf entry of u
 *         (TVLQG_ERR_NONFINITE_ARG) is the fallback (the fallback input pushed, k advances)
 */
tvlqg_status tvlqg_lqg_track_f32(tvlqg_lqg_f32 *s, const float *y, uint32_t valid,
                                 const float *u, uint32_t *info);

/**
 * @brief The mask of the sensors to power up for the next step (the schedule at k).
 * @return the mask; 0 if s is NULL or not initialised, or past the horizon under
 *         TVLQG_LQG_PAST_ERROR (under TVLQG_LQG_PAST_HOLD: the last step's mask; periodic:
 *         the mask of the phase)
 */
uint32_t tvlqg_lqg_sensors_next_f32(const tvlqg_lqg_f32 *s);

/** @brief The index k of the next step (steps taken since init); 0 if s is NULL or not
 *         initialised. */
uint32_t tvlqg_lqg_step_index_f32(const tvlqg_lqg_f32 *s);

/**
 * @brief CRC-32 (IEEE 802.3, reflected polynomial 0xEDB88320: zlib.crc32's) register update over
 *        `count` elements of `size` bytes (1, 2, 4 or 8: integers or IEEE-754 scalars), each fed
 *        least significant byte first whatever the target's byte order: the CRC of the tables'
 *        little-endian image. Start with TVLQG_LQG_CRC32_INIT, end with ^ TVLQG_LQG_CRC32_INIT.
 *        Bitwise, no lookup table (no data in flash): the bytes go through tvlqg_crc32
 *        (tvlqg_status.h), the family's one CRC routine.
 */
uint32_t tvlqg_lqg_crc32_f32(uint32_t crc, const void *data, size_t count, uint32_t size);

/** @brief Double build of tvlqg_lqg_crc32_f32 (the same function: one per runtime object). */
uint32_t tvlqg_lqg_crc32_f64(uint32_t crc, const void *data, size_t count, uint32_t size);

/** @brief Double build of tvlqg_lqg_init_f32. */
tvlqg_status tvlqg_lqg_init_f64(tvlqg_lqg_f64 *s, const tvlqg_lqg_tables_f64 *tab,
                                double *u_hist, double *xhat, double *P, double *work,
                                uint32_t *idx);

/** @brief Double build of tvlqg_lqg_init_with_f32. */
tvlqg_status tvlqg_lqg_init_with_f64(tvlqg_lqg_f64 *s, const tvlqg_lqg_tables_f64 *tab,
                                     double *u_hist, double *xhat, double *P, double *work,
                                     uint32_t *idx, const double *x0, const double *u_past);

/** @brief Double build of tvlqg_lqg_step_f32. */
tvlqg_status tvlqg_lqg_step_f64(tvlqg_lqg_f64 *s, const double *y, uint32_t valid,
                                double *u_out, uint32_t *info);

/** @brief Double build of tvlqg_lqg_applied_f32. */
tvlqg_status tvlqg_lqg_applied_f64(tvlqg_lqg_f64 *s, const double *u);

/** @brief Double build of tvlqg_lqg_track_f32. */
tvlqg_status tvlqg_lqg_track_f64(tvlqg_lqg_f64 *s, const double *y, uint32_t valid,
                                 const double *u, uint32_t *info);

/** @brief Double build of tvlqg_lqg_sensors_next_f32. */
uint32_t tvlqg_lqg_sensors_next_f64(const tvlqg_lqg_f64 *s);

/** @brief Double build of tvlqg_lqg_step_index_f32. */
uint32_t tvlqg_lqg_step_index_f64(const tvlqg_lqg_f64 *s);

/**
 * @brief Switch s to the tables tab (a member of a controller family, docs/sweeps.md): xhat,
 *        the ring and its head, k, the phase, the last applied input (and P, runtime mode) are
 *        kept; the next step is tab's step k on them. tab must read them as s's tables do: the
 *        same n, m, d, sensors, sensor rows, steps, mode, information pattern, past-horizon
 *        policy and on_error (a PAST_STATIONARY instance handed over to its periodic tables
 *        reads those: finite tables are then refused). tab is checked as init checks it.
 * @return TVLQG_OK; refused with the instance unchanged, checked in this order: TVLQG_ERR_NULL
 *         (s), TVLQG_ERR_NOT_INITIALIZED, TVLQG_ERR_CORRUPT, TVLQG_ERR_NULL (tab),
 *         TVLQG_ERR_CONFIG (tab not valid, or not compatible with the instance)
 */
tvlqg_status tvlqg_lqg_select_f32(tvlqg_lqg_f32 *s, const tvlqg_lqg_tables_f32 *tab);

/** @brief Double build of tvlqg_lqg_select_f32. */
tvlqg_status tvlqg_lqg_select_f64(tvlqg_lqg_f64 *s, const tvlqg_lqg_tables_f64 *tab);

/** tvlqg_lqg_select_f32/_f64 exist (controller families of specs with sensors). */
#define TVLQG_LQG_HAS_SELECT 1

#ifdef __cplusplus
}
#endif

#endif /* TVLQG_LQG_H */
