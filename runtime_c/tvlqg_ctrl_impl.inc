/*
 * tvlqg_ctrl_impl.inc: the body of init, step, applied, track, select and step_index, written once for
 * both scalar builds. Included by tvlqg_ctrl_f32.c and tvlqg_ctrl_f64.c after they define
 *   TVLQG_T         the scalar type (float or double)
 *   TVLQG_BITS      the unsigned integer of its size (uint32_t or uint64_t)
 *   TVLQG_EXP_MASK  the exponent bits of TVLQG_T (all ones exactly for NaN and +-Inf)
 *   TVLQG_FN(x)     the name suffix (x##_f32 or x##_f64)
 *   TVLQG_GAINS     the gains struct type
 *   TVLQG_CTRL      the instance struct type
 * Seed 000, Theorem 2, eq. (27). No libm. Finiteness is read from the bits (copied with memcpy,
 * which the compiler inlines), not from IEEE comparisons that -ffinite-math-only would fold away.
 * The contract (what k, the ring and u_out are after each status) is in tvlqg_ctrl.h.
 */

/* True iff v is neither NaN nor infinite: its exponent bits are not all ones. */
static int TVLQG_FN(tvlqg_ctrl_finite)(TVLQG_T v)
{
    TVLQG_BITS bits;
    memcpy(&bits, &v, sizeof bits);
    return (bits & TVLQG_EXP_MASK) != TVLQG_EXP_MASK;
}

/* True iff v is a NaN: exponent bits all ones and a mantissa bit set (the sign shifted out). */
static int TVLQG_FN(tvlqg_ctrl_nan)(TVLQG_T v)
{
    TVLQG_BITS bits;
    memcpy(&bits, &v, sizeof bits);
    return (TVLQG_BITS)(bits << 1) > (TVLQG_BITS)(TVLQG_EXP_MASK << 1);
}

/* v clamped to [lo[i], hi[i]] (a NULL table: no bound on that side). Exact: a comparison and a
   copy, no rounding. v must be finite. */
static TVLQG_T TVLQG_FN(tvlqg_ctrl_clamp)(const TVLQG_GAINS *g, uint32_t i, TVLQG_T v)
{
    if (g->u_min != NULL && v < g->u_min[i]) {
        v = g->u_min[i];
    }
    if (g->u_max != NULL && v > g->u_max[i]) {
        v = g->u_max[i];
    }
    return v;
}

/* Rows of the input history (tvlqg_ctrl.h, TVLQG_CTRL_HIST_ROWS). */
static uint32_t TVLQG_FN(tvlqg_ctrl_rows)(const TVLQG_GAINS *g)
{
    return TVLQG_CTRL_HIST_ROWS(g->d, g->on_error);
}

/* The physical row of the last pushed input u_{k-1} (or u_{-1} after init); rows > 0. */
static uint32_t TVLQG_FN(tvlqg_ctrl_newest)(const TVLQG_CTRL *ctrl)
{
    const uint32_t d = ctrl->gains->d;
    if (d == 0U) {
        return 0U; /* the one row that holds the last applied input */
    }
    return (ctrl->head == 0U) ? d - 1U : ctrl->head - 1U;
}

/* The fallback input of entry i (zero, or the last applied input if it is finite), clamped. */
static TVLQG_T TVLQG_FN(tvlqg_ctrl_fallback)(const TVLQG_CTRL *ctrl, uint32_t i)
{
    const TVLQG_GAINS *g = ctrl->gains;
    TVLQG_T v = (TVLQG_T)0;
    if (g->on_error == (uint32_t)TVLQG_ON_ERROR_HOLD) {
        const TVLQG_T held =
            ctrl->u_hist[(size_t)TVLQG_FN(tvlqg_ctrl_newest)(ctrl) * g->m + i];
        if (TVLQG_FN(tvlqg_ctrl_finite)(held)) {
            v = held;
        }
    }
    return TVLQG_FN(tvlqg_ctrl_clamp)(g, i, v);
}

/* The status of the checks every call on an instance starts with: TVLQG_OK for an initialised
   instance whose indices are in range (the only kind that may be read or written further). */
static tvlqg_status TVLQG_FN(tvlqg_ctrl_usable)(const TVLQG_CTRL *ctrl)
{
    const TVLQG_GAINS *g;
    if (ctrl == NULL) {
        return TVLQG_ERR_NULL;
    }
    g = ctrl->gains;
    if (ctrl->magic != (uint32_t)TVLQG_CTRL_MAGIC || g == NULL) {
        return TVLQG_ERR_NOT_INITIALIZED;
    }
    if (TVLQG_FN(tvlqg_ctrl_rows)(g) > 0U && ctrl->u_hist == NULL) {
        return TVLQG_ERR_CORRUPT;
    }
    if ((g->d > 0U) ? (ctrl->head >= g->d) : (ctrl->head != 0U)) {
        return TVLQG_ERR_CORRUPT; /* an out-of-range head would index outside the ring */
    }
    return TVLQG_OK;
}

/* Record u (m entries, or the fallback if u is NULL) as the input of this step: it replaces
   u_{k-d}, the oldest row (with d = 0 the row of the last applied input, if there is one); then
   the ring starts at u_{k+1-d} and k advances (saturating). */
static void TVLQG_FN(tvlqg_ctrl_push)(TVLQG_CTRL *ctrl, const TVLQG_T *u)
{
    const TVLQG_GAINS *g = ctrl->gains;
    const uint32_t m = g->m;
    if (TVLQG_FN(tvlqg_ctrl_rows)(g) > 0U) {
        TVLQG_T *slot = ctrl->u_hist + (size_t)ctrl->head * m;
        uint32_t i;
        for (i = 0U; i < m; ++i) {
            /* the fallback reads the newest row before this entry is written; with d = 1 that
               row is the slot itself, and entry i is read before it is overwritten */
            slot[i] = (u != NULL) ? u[i] : TVLQG_FN(tvlqg_ctrl_fallback)(ctrl, i);
        }
    }
    if (g->d > 0U) {
        ctrl->head = (ctrl->head + 1U == g->d) ? 0U : ctrl->head + 1U;
    }
    if (ctrl->k != UINT32_MAX) {
        ctrl->k += 1U;
    }
}

static tvlqg_status TVLQG_FN(tvlqg_check_gains)(const TVLQG_GAINS *g)
{
    uint32_t i;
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
    if (g->on_error > (uint32_t)TVLQG_ON_ERROR_HOLD) {
        return TVLQG_ERR_CONFIG;
    }
    for (i = 0U; i < g->m; ++i) {
        /* NaN bounds and u_min >= u_max are refused; +-Inf is a missing bound */
        if ((g->u_min != NULL && TVLQG_FN(tvlqg_ctrl_nan)(g->u_min[i]))
            || (g->u_max != NULL && TVLQG_FN(tvlqg_ctrl_nan)(g->u_max[i]))) {
            return TVLQG_ERR_CONFIG;
        }
        if (g->u_min != NULL && g->u_max != NULL && !(g->u_min[i] < g->u_max[i])) {
            return TVLQG_ERR_CONFIG;
        }
    }
    return TVLQG_OK;
}

tvlqg_status TVLQG_FN(tvlqg_ctrl_init)(TVLQG_CTRL *ctrl, const TVLQG_GAINS *gains,
                                       TVLQG_T *u_hist, const TVLQG_T *u_past)
{
    tvlqg_status status;
    uint32_t i, b, rows;

    if (ctrl == NULL) {
        return TVLQG_ERR_NULL;
    }
    ctrl->magic = 0U;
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
    rows = TVLQG_FN(tvlqg_ctrl_rows)(gains);
    if (rows > 0U && u_hist == NULL) {
        return TVLQG_ERR_NULL; /* d = 0 with the hold fallback: the row of the last input */
    }
    for (i = 0U, b = 0U; i < gains->d * gains->m; ++i, b = (b + 1U == gains->m) ? 0U : b + 1U) {
        const TVLQG_T v = u_past[i]; /* u_{-d+j}[b], i = j*m + b */
        if (!TVLQG_FN(tvlqg_ctrl_finite)(v)) {
            return TVLQG_ERR_NONFINITE_ARG;
        }
        if ((gains->u_min != NULL && v < gains->u_min[b])
            || (gains->u_max != NULL && v > gains->u_max[b])) {
            return TVLQG_ERR_LIMITS;
        }
    }
    if (gains->d > 0U) {
        for (i = 0U; i < gains->d * gains->m; ++i) {
            u_hist[i] = u_past[i];
        }
    } else if (rows > 0U) {
        for (i = 0U; i < gains->m; ++i) {
            u_hist[i] = TVLQG_FN(tvlqg_ctrl_clamp)(gains, i, (TVLQG_T)0); /* nothing applied yet */
        }
    }
    ctrl->u_hist = (rows > 0U) ? u_hist : NULL;
    ctrl->gains = gains;
    ctrl->magic = (uint32_t)TVLQG_CTRL_MAGIC;
    return TVLQG_OK;
}

tvlqg_status TVLQG_FN(tvlqg_ctrl_step)(TVLQG_CTRL *ctrl, const TVLQG_T *x, TVLQG_T *u_out)
{
    const TVLQG_GAINS *g;
    const TVLQG_T *Kx = NULL;
    const TVLQG_T *Ku = NULL;
    const TVLQG_T *k_off = NULL;
    uint32_t n, m, d, i, j;
    tvlqg_status status = TVLQG_FN(tvlqg_ctrl_usable)(ctrl);

    if (status != TVLQG_OK) {
        if (status == TVLQG_ERR_CORRUPT && u_out != NULL) {
            for (i = 0U; i < ctrl->gains->m; ++i) { /* the ring is not to be trusted: zero */
                u_out[i] = TVLQG_FN(tvlqg_ctrl_clamp)(ctrl->gains, i, (TVLQG_T)0);
            }
        }
        return status; /* nothing can be pushed: the instance is left as it is */
    }
    g = ctrl->gains;
    n = g->n;
    m = g->m;
    d = g->d;

    if (u_out == NULL || x == NULL) {
        status = TVLQG_ERR_NULL;
    } else {
        for (j = 0U; j < n; ++j) {
            if (!TVLQG_FN(tvlqg_ctrl_finite)(x[j])) {
                status = TVLQG_ERR_NONFINITE_ARG;
                break;
            }
        }
    }

    /* Pick the gains of this step (eq. 27 at time k, or the past-horizon policy); k is only an
       index below steps. */
    if (status == TVLQG_OK) {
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
            status = TVLQG_ERR_PAST_HORIZON;
        }
    }

    if (status == TVLQG_OK) {
        /* Offsets, not pointers: Ku and u_hist are NULL when d == 0, and stepping a pointer past
           the end of a table would be undefined behaviour even if it is never dereferenced. */
        const size_t ring_len = (size_t)d * m;
        const size_t head_at = (size_t)ctrl->head * m;
        const TVLQG_T *hist = ctrl->u_hist;
        for (i = 0U; i < m; ++i) {
            const TVLQG_T *kx_row = Kx + (size_t)i * n;
            size_t ku_at = (size_t)i * m;               /* Ku[j][i][0], j = 0 */
            size_t u_at = head_at;                      /* u_{k-d+j}[0], j = 0 */
            TVLQG_T acc = (TVLQG_T)0;
            for (j = 0U; j < n; ++j) {
                acc += kx_row[j] * x[j];
            }
            for (j = 0U; j < d; ++j) {
                uint32_t b;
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
            if (!TVLQG_FN(tvlqg_ctrl_finite)(u_out[i])) {
                status = TVLQG_ERR_NONFINITE_RESULT;
                break;
            }
        }
    }

    if (status == TVLQG_OK) {
        for (i = 0U; i < m; ++i) { /* clamp, then push */
            u_out[i] = TVLQG_FN(tvlqg_ctrl_clamp)(g, i, u_out[i]);
        }
        TVLQG_FN(tvlqg_ctrl_push)(ctrl, u_out);
    } else {
        if (u_out != NULL) {
            for (i = 0U; i < m; ++i) {
                u_out[i] = TVLQG_FN(tvlqg_ctrl_fallback)(ctrl, i);
            }
        }
        TVLQG_FN(tvlqg_ctrl_push)(ctrl, (u_out != NULL) ? u_out : NULL);
    }
    return status;
}

tvlqg_status TVLQG_FN(tvlqg_ctrl_applied)(TVLQG_CTRL *ctrl, const TVLQG_T *u)
{
    const TVLQG_GAINS *g;
    uint32_t i;
    tvlqg_status status = TVLQG_FN(tvlqg_ctrl_usable)(ctrl);

    if (status != TVLQG_OK) {
        return status;
    }
    g = ctrl->gains;
    if (u == NULL) {
        return TVLQG_ERR_NULL;
    }
    for (i = 0U; i < g->m; ++i) {
        if (!TVLQG_FN(tvlqg_ctrl_finite)(u[i])) {
            return TVLQG_ERR_NONFINITE_ARG; /* keep what was recorded (the step's output) */
        }
    }
    if (TVLQG_FN(tvlqg_ctrl_rows)(g) > 0U) {
        TVLQG_T *slot = ctrl->u_hist + (size_t)TVLQG_FN(tvlqg_ctrl_newest)(ctrl) * g->m;
        for (i = 0U; i < g->m; ++i) {
            slot[i] = u[i];
        }
    }
    return TVLQG_OK; /* (d = 0 with the zero fallback: the law keeps no past input) */
}

tvlqg_status TVLQG_FN(tvlqg_ctrl_track)(TVLQG_CTRL *ctrl, const TVLQG_T *x, const TVLQG_T *u)
{
    tvlqg_status status = TVLQG_FN(tvlqg_ctrl_usable)(ctrl);

    (void)x; /* the state-feedback law keeps no state estimate */
    if (status != TVLQG_OK) {
        return status;
    }
    if (u == NULL) {
        status = TVLQG_ERR_NULL;
    } else {
        uint32_t i;
        for (i = 0U; i < ctrl->gains->m; ++i) {
            if (!TVLQG_FN(tvlqg_ctrl_finite)(u[i])) {
                status = TVLQG_ERR_NONFINITE_ARG;
                break;
            }
        }
    }
    if (status == TVLQG_OK) {
        TVLQG_FN(tvlqg_ctrl_push)(ctrl, u);
    } else {
        TVLQG_FN(tvlqg_ctrl_push)(ctrl, NULL); /* what reached the plant is unknown: the fallback */
    }
    return status;
}

tvlqg_status TVLQG_FN(tvlqg_ctrl_select)(TVLQG_CTRL *ctrl, const TVLQG_GAINS *gains)
{
    const TVLQG_GAINS *g;
    tvlqg_status status = TVLQG_FN(tvlqg_ctrl_usable)(ctrl);

    if (status != TVLQG_OK) {
        return status;
    }
    if (gains == NULL) {
        return TVLQG_ERR_NULL;
    }
    status = TVLQG_FN(tvlqg_check_gains)(gains);
    if (status != TVLQG_OK) {
        return status;
    }
    g = ctrl->gains;
    /* the ring, its head and k carry over: the new tables must read them as the old did */
    if (gains->n != g->n || gains->m != g->m || gains->d != g->d || gains->steps != g->steps
        || gains->past_horizon != g->past_horizon || gains->on_error != g->on_error) {
        return TVLQG_ERR_CONFIG;
    }
    ctrl->gains = gains;
    return TVLQG_OK;
}

uint32_t TVLQG_FN(tvlqg_ctrl_step_index)(const TVLQG_CTRL *ctrl)
{
    if (ctrl == NULL || ctrl->magic != (uint32_t)TVLQG_CTRL_MAGIC) {
        return 0U;
    }
    return ctrl->k;
}

tvlqg_status TVLQG_FN(tvlqg_ctrl_tables_check)(const TVLQG_GAINS *gains)
{
    const size_t z = sizeof(TVLQG_T);
    size_t mn, dmm;
    uint32_t crc = 0U;
    tvlqg_status status;

    if (gains == NULL) {
        return TVLQG_ERR_NULL;
    }
    status = TVLQG_FN(tvlqg_check_gains)(gains);
    if (status != TVLQG_OK) {
        return status;
    }
    mn = (size_t)gains->m * gains->n;
    dmm = (size_t)gains->d * gains->m * gains->m;
    if (gains->steps > 0U) {
        crc = tvlqg_crc32(crc, gains->Kx, (size_t)gains->steps * mn * z);
        if (gains->d > 0U) {
            crc = tvlqg_crc32(crc, gains->Ku, (size_t)gains->steps * dmm * z);
        }
        crc = tvlqg_crc32(crc, gains->k_off, (size_t)gains->steps * gains->m * z);
    }
    if (gains->past_horizon == TVLQG_PAST_STATIONARY) {
        crc = tvlqg_crc32(crc, gains->Kx_inf, mn * z);
        if (gains->d > 0U) {
            crc = tvlqg_crc32(crc, gains->Ku_inf, dmm * z);
        }
        crc = tvlqg_crc32(crc, gains->k_off_inf, (size_t)gains->m * z);
    }
    if (gains->d > 0U && gains->u_past != NULL) {
        crc = tvlqg_crc32(crc, gains->u_past, (size_t)gains->d * gains->m * z);
    }
    if (gains->u_min != NULL) {
        crc = tvlqg_crc32(crc, gains->u_min, (size_t)gains->m * z);
    }
    if (gains->u_max != NULL) {
        crc = tvlqg_crc32(crc, gains->u_max, (size_t)gains->m * z);
    }
    return (crc == gains->tables_crc32) ? TVLQG_OK : TVLQG_ERR_CORRUPT;
}
