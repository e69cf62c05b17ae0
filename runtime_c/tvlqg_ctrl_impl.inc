/*
 * tvlqg_ctrl_impl.inc: the body of init and step, written once for both scalar builds.
 * Included by tvlqg_ctrl_f32.c and tvlqg_ctrl_f64.c after they define
 *   TVLQG_T      the scalar type (float or double)
 *   TVLQG_FN(x)  the name suffix (x##_f32 or x##_f64)
 *   TVLQG_GAINS  the gains struct type
 *   TVLQG_CTRL   the instance struct type
 * Seed 000, Theorem 2, eq. (27). No libm: finiteness is tested as (v - v) == 0, which is false
 * exactly for NaN and +-Inf under IEEE 754 (do not build with -ffast-math).
 */

/* True iff v is neither NaN nor infinite. */
#define TVLQG_IS_FINITE(v) (((v) - (v)) == (TVLQG_T)0)

static void TVLQG_FN(tvlqg_zero)(TVLQG_T *dst, uint32_t count)
{
    uint32_t i;
    for (i = 0U; i < count; ++i) {
        dst[i] = (TVLQG_T)0;
    }
}

static tvlqg_status TVLQG_FN(tvlqg_check_gains)(const TVLQG_GAINS *g)
{
    if (g->n == 0U || g->m == 0U) {
        return TVLQG_ERR_CONFIG;
    }
    if (g->steps > 0U) {
        if (g->Kx == NULL || g->k_off == NULL || (g->d > 0U && g->Ku == NULL)) {
            return TVLQG_ERR_CONFIG;
        }
    }
    switch (g->past_horizon) {
    case TVLQG_PAST_ERROR:
    case TVLQG_PAST_HOLD:
        if (g->steps == 0U) {
            return TVLQG_ERR_CONFIG; /* nothing to run or to hold */
        }
        break;
    case TVLQG_PAST_STATIONARY:
        if (g->Kx_inf == NULL || g->k_off_inf == NULL || (g->d > 0U && g->Ku_inf == NULL)) {
            return TVLQG_ERR_CONFIG;
        }
        break;
    default:
        return TVLQG_ERR_CONFIG;
    }
    return TVLQG_OK;
}

tvlqg_status TVLQG_FN(tvlqg_ctrl_init)(TVLQG_CTRL *ctrl, const TVLQG_GAINS *gains,
                                       TVLQG_T *u_hist, const TVLQG_T *u_past)
{
    tvlqg_status status;

    if (ctrl == NULL) {
        return TVLQG_ERR_NULL;
    }
    ctrl->gains = NULL;
    ctrl->u_hist = NULL;
    ctrl->head = 0U;
    ctrl->k = 0U;
    if (gains == NULL) {
        return TVLQG_ERR_NULL;
    }
    if (gains->d > 0U && (u_hist == NULL || u_past == NULL)) {
        return TVLQG_ERR_NULL;
    }
    status = TVLQG_FN(tvlqg_check_gains)(gains);
    if (status != TVLQG_OK) {
        return status;
    }
    if (gains->d > 0U) {
        uint32_t i;
        for (i = 0U; i < gains->d * gains->m; ++i) {
            u_hist[i] = u_past[i];
        }
        ctrl->u_hist = u_hist;
    }
    ctrl->gains = gains;
    return TVLQG_OK;
}

tvlqg_status TVLQG_FN(tvlqg_ctrl_step)(TVLQG_CTRL *ctrl, const TVLQG_T *x, TVLQG_T *u_out)
{
    const TVLQG_GAINS *g;
    const TVLQG_T *Kx;
    const TVLQG_T *Ku;
    const TVLQG_T *k_off;
    const TVLQG_T *hist;
    size_t ring_len, head_at;
    uint32_t n, m, d, i, j, b;

    if (ctrl == NULL) {
        return TVLQG_ERR_NULL;
    }
    g = ctrl->gains;
    if (g == NULL) {
        return TVLQG_ERR_NOT_INITIALIZED; /* sizes unknown: u_out cannot be cleared */
    }
    n = g->n;
    m = g->m;
    d = g->d;
    if (u_out == NULL) {
        return TVLQG_ERR_NULL;
    }
    if (x == NULL) {
        TVLQG_FN(tvlqg_zero)(u_out, m);
        return TVLQG_ERR_NULL;
    }
    for (j = 0U; j < n; ++j) {
        if (!TVLQG_IS_FINITE(x[j])) {
            TVLQG_FN(tvlqg_zero)(u_out, m);
            return TVLQG_ERR_NONFINITE_ARG;
        }
    }

    /* Pick the gains of this step (eq. 27 at time k, or the past-horizon policy). */
    if (ctrl->k < g->steps || g->past_horizon == TVLQG_PAST_HOLD) {
        const uint32_t t = (ctrl->k < g->steps) ? ctrl->k : g->steps - 1U;
        Kx = g->Kx + (size_t)t * m * n;
        Ku = (d > 0U) ? g->Ku + (size_t)t * d * m * m : NULL;
        k_off = g->k_off + (size_t)t * m;
    } else if (g->past_horizon == TVLQG_PAST_STATIONARY) {
        Kx = g->Kx_inf;
        Ku = g->Ku_inf;
        k_off = g->k_off_inf;
    } else {
        TVLQG_FN(tvlqg_zero)(u_out, m);
        return TVLQG_ERR_PAST_HORIZON;
    }

    /* Offsets, not pointers: Ku and u_hist are NULL when d == 0, and stepping a pointer past
       the end of a table would be undefined behaviour even if it is never dereferenced. */
    ring_len = (size_t)d * m;
    hist = ctrl->u_hist;
    head_at = (size_t)ctrl->head * m;
    for (i = 0U; i < m; ++i) {
        const TVLQG_T *kx_row = Kx + (size_t)i * n;
        size_t ku_at = (size_t)i * m;               /* Ku[j][i][0], j = 0 */
        size_t u_at = head_at;                      /* u_{k-d+j}[0], j = 0 */
        TVLQG_T acc = (TVLQG_T)0;
        for (j = 0U; j < n; ++j) {
            acc += kx_row[j] * x[j];
        }
        for (j = 0U; j < d; ++j) {
            for (b = 0U; b < m; ++b) {
                acc += Ku[ku_at + b] * hist[u_at + b];
            }
            ku_at += (size_t)m * m;
            u_at += m;
            if (u_at == ring_len) {
                u_at = 0U; /* wrap around */
            }
        }
        acc += k_off[i];
        u_out[i] = -acc;
    }
    for (i = 0U; i < m; ++i) {
        if (!TVLQG_IS_FINITE(u_out[i])) {
            TVLQG_FN(tvlqg_zero)(u_out, m);
            return TVLQG_ERR_NONFINITE_RESULT;
        }
    }

    /* u_k replaces u_{k-d}, the oldest row; the ring then starts at u_{k+1-d}. */
    if (d > 0U) {
        TVLQG_T *slot = ctrl->u_hist + (size_t)ctrl->head * m;
        for (i = 0U; i < m; ++i) {
            slot[i] = u_out[i];
        }
        ctrl->head = (ctrl->head + 1U == d) ? 0U : ctrl->head + 1U;
    }
    if (ctrl->k != UINT32_MAX) {
        ctrl->k += 1U;
    }
    return TVLQG_OK;
}

#undef TVLQG_IS_FINITE
