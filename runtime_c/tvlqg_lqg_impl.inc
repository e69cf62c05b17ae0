/*
 * tvlqg_lqg_impl.inc: the body of the scheduled LQG runtime (init, step, sensors_next,
 * step_index), written once for both scalar builds (see tvlqg_lqg.h for the equations, layouts,
 * the operation order and what every status leaves behind). Included by tvlqg_lqg_f32.c and
 * tvlqg_lqg_f64.c after they define
 *   TVLQG_T           the scalar type (float or double)
 *   TVLQG_FN(x)       the name suffix (x##_f32 or x##_f64)
 *   TVLQG_LQG_TABLES  the tables struct, TVLQG_LQG the instance.
 * The LDL' factorisation and solve are the shared kernel of tvlqg_ldl.h. No libm: finiteness is
 * read from the exponent bits (tvlqg_lqg_finite_f32/_f64 of tvlqg_lqg_guard.h), range checks are
 * comparisons of finite values only.
 */

#define TVLQG_IS_FINITE(v) TVLQG_FN(tvlqg_lqg_finite)(v)

/* The light build (-DTVLQG_LQG_ONLY_PRECOMPUTED): the runtime mode's code is dead (the compiler
   drops it) and init refuses runtime-mode tables with TVLQG_ERR_CONFIG. */
#ifdef TVLQG_LQG_ONLY_PRECOMPUTED
#define TVLQG_LQG_IS_RUNTIME(tab) ((void)(tab), 0)
#else
#define TVLQG_LQG_IS_RUNTIME(tab) ((tab)->mode == TVLQG_LQG_RUNTIME)
#endif

/* Periodic tables (API 5): one period looped for ever, the law stored once. */
#define TVLQG_LQG_IS_PERIODIC(tab) ((tab)->past_horizon == TVLQG_LQG_PAST_PERIODIC)

/* Base of a per-step table at step t (t = 0 if the table is stored once). */
static const TVLQG_T *TVLQG_FN(tvlqg_lqg_at)(const TVLQG_T *table, uint32_t varying, uint32_t bit,
                                             uint32_t t, size_t size)
{
    return ((varying & bit) != 0U) ? table + (size_t)t * size : table;
}

/* The schedule's mask at step t (t < steps). */
static uint32_t TVLQG_FN(tvlqg_lqg_on)(const TVLQG_LQG_TABLES *tab, uint32_t t)
{
    const size_t bytes = ((size_t)tab->sensors + 7U) / 8U;
    uint32_t mask = 0U, j;
    for (j = 0U; j < tab->sensors; ++j) {
        if ((((uint32_t)tab->sched[(size_t)t * bytes + j / 8U] >> (j % 8U)) & 1U) != 0U) {
            mask |= (uint32_t)1U << j;
        }
    }
    return mask;
}

/* Rows of the sensors in mask. */
static uint32_t TVLQG_FN(tvlqg_lqg_rows_of)(const TVLQG_LQG_TABLES *tab, uint32_t mask)
{
    uint32_t j, q = 0U;
    for (j = 0U; j < tab->sensors; ++j) {
        if (((mask >> j) & 1U) != 0U) {
            q += (uint32_t)tab->sensor_row[j + 1U] - (uint32_t)tab->sensor_row[j];
        }
    }
    return q;
}

/* Values of a packed lower triangle of order q. */
static uint32_t TVLQG_FN(tvlqg_lqg_tri)(uint32_t q)
{
    return q * (q + 1U) / 2U;
}

/* The sensors with a gate threshold > 0. */
static uint32_t TVLQG_FN(tvlqg_lqg_gated)(const TVLQG_LQG_TABLES *tab)
{
    uint32_t j, mask = 0U;
    if (tab->gate == NULL) {
        return 0U;
    }
    for (j = 0U; j < tab->sensors; ++j) {
        if (tab->gate[j] > (TVLQG_T)0) {
            mask |= (uint32_t)1U << j;
        }
    }
    return mask;
}

/* Values of S_inv of the gated sensors in mask (precomputed mode). */
static uint32_t TVLQG_FN(tvlqg_lqg_gate_values)(const TVLQG_LQG_TABLES *tab, uint32_t mask)
{
    uint32_t j, count = 0U;
    for (j = 0U; j < tab->sensors; ++j) {
        if (((mask >> j) & 1U) != 0U) {
            count += TVLQG_FN(tvlqg_lqg_tri)((uint32_t)tab->sensor_row[j + 1U]
                                             - (uint32_t)tab->sensor_row[j]);
        }
    }
    return count;
}

/* v finite and, with a bound, -bound <= v <= bound. */
static int TVLQG_FN(tvlqg_lqg_in_range)(TVLQG_T v, const TVLQG_T *bound, uint32_t i)
{
    if (!TVLQG_IS_FINITE(v)) {
        return 0;
    }
    return bound == NULL || (v <= bound[i] && v >= -bound[i]);
}

static int TVLQG_FN(tvlqg_lqg_vector_ok)(const TVLQG_T *v, uint32_t count, const TVLQG_T *bound)
{
    uint32_t i;
    for (i = 0U; i < count; ++i) {
        if (!TVLQG_FN(tvlqg_lqg_in_range)(v[i], bound, i)) {
            return 0;
        }
    }
    return 1;
}

/* v clamped to [u_min[i], u_max[i]] (a NULL table: no bound on that side). Exact: a comparison
   and a copy, no rounding. */
static TVLQG_T TVLQG_FN(tvlqg_lqg_clamp)(const TVLQG_LQG_TABLES *tab, uint32_t i, TVLQG_T v)
{
    if (tab->u_min != NULL && v < tab->u_min[i]) {
        v = tab->u_min[i];
    }
    if (tab->u_max != NULL && v > tab->u_max[i]) {
        v = tab->u_max[i];
    }
    return v;
}

/* Every entry of the m inputs v within [u_min, u_max]. */
static int TVLQG_FN(tvlqg_lqg_within)(const TVLQG_LQG_TABLES *tab, const TVLQG_T *v)
{
    uint32_t i;
    for (i = 0U; i < tab->m; ++i) {
        if ((tab->u_min != NULL && v[i] < tab->u_min[i])
            || (tab->u_max != NULL && v[i] > tab->u_max[i])) {
            return 0;
        }
    }
    return 1;
}

/* The limits: no NaN entry (+-Inf is a missing bound), u_min[i] < u_max[i]. */
static int TVLQG_FN(tvlqg_lqg_limits_sane)(const TVLQG_LQG_TABLES *tab)
{
    uint32_t i;
    for (i = 0U; i < tab->m; ++i) {
        if ((tab->u_min != NULL && !(tab->u_min[i] == tab->u_min[i]))
            || (tab->u_max != NULL && !(tab->u_max[i] == tab->u_max[i]))
            || (tab->u_min != NULL && tab->u_max != NULL && !(tab->u_min[i] < tab->u_max[i]))
            || (tab->u_min != NULL && tab->u_min[i] > (TVLQG_T)0 && !TVLQG_IS_FINITE(tab->u_min[i]))
            || (tab->u_max != NULL && tab->u_max[i] < (TVLQG_T)0
                && !TVLQG_IS_FINITE(tab->u_max[i]))) {
            return 0; /* NaN, an empty interval, u_min = +Inf or u_max = -Inf */
        }
    }
    return 1;
}

/* Every entry finite and > 0 (bounds) or >= 0 (gate thresholds); NULL is fine. */
static int TVLQG_FN(tvlqg_lqg_limits_ok)(const TVLQG_T *v, uint32_t count, int zero_ok)
{
    uint32_t i;
    if (v == NULL) {
        return 1;
    }
    for (i = 0U; i < count; ++i) {
        if (!TVLQG_IS_FINITE(v[i]) || v[i] < (TVLQG_T)0 || (!zero_ok && !(v[i] > (TVLQG_T)0))) {
            return 0;
        }
    }
    return 1;
}

/* A start value: TVLQG_OK, TVLQG_ERR_NONFINITE_ARG or TVLQG_ERR_RANGE. */
static tvlqg_status TVLQG_FN(tvlqg_lqg_start_ok)(const TVLQG_T *v, uint32_t count,
                                                 const TVLQG_T *bound)
{
    uint32_t i;
    for (i = 0U; i < count; ++i) {
        if (!TVLQG_IS_FINITE(v[i])) {
            return TVLQG_ERR_NONFINITE_ARG;
        }
    }
    return TVLQG_FN(tvlqg_lqg_vector_ok)(v, count, bound) ? TVLQG_OK : TVLQG_ERR_RANGE;
}

/* The runtime mode's noise tables (API 4): Abar with phi2 (and Bbar if there are delays), rho
   only with them; Cbar with g_var; phi2 and g_var finite and >= 0; wv_cov only control first. */
static int TVLQG_FN(tvlqg_lqg_noise_ok)(const TVLQG_LQG_TABLES *tab)
{
    const uint32_t copies = ((tab->varying & TVLQG_LQG_TV_PHI2) != 0U) ? tab->steps : 1U;
    if ((tab->Abar == NULL)
        ? (tab->phi2 != NULL || tab->Bbar != NULL || tab->rho != NULL)
        : (tab->phi2 == NULL || (tab->n_delays > 0U) != (tab->Bbar != NULL))) {
        return 0;
    }
    if ((tab->Cbar == NULL) != (tab->g_var == NULL)
        || (tab->wv_cov != NULL && tab->information != TVLQG_LQG_CONTROL_FIRST)
        || !TVLQG_FN(tvlqg_lqg_limits_ok)(tab->g_var, tab->sensors, 1)) {
        return 0;
    }
    return tab->phi2 == NULL || TVLQG_FN(tvlqg_lqg_limits_ok)(tab->phi2, copies, 1);
}

static tvlqg_status TVLQG_FN(tvlqg_lqg_check)(const TVLQG_LQG_TABLES *tab)
{
    uint32_t i, t, gated;
    if (tab->n == 0U || tab->m == 0U || tab->steps == 0U || tab->sensors == 0U
        || tab->sensors > TVLQG_LQG_MAX_SENSORS || tab->rows == 0U
        || tab->sched == NULL || tab->sensor_row == NULL || tab->Kx == NULL || tab->A == NULL
        || tab->C == NULL || tab->x0 == NULL
        || (tab->d > 0U && (tab->Ku == NULL || tab->u_past == NULL))
        || (tab->n_delays > 0U && (tab->delays == NULL || tab->B == NULL))
        || tab->information > TVLQG_LQG_CONTROL_FIRST
        || tab->past_horizon > TVLQG_LQG_PAST_STATIONARY
        || (tab->past_horizon == TVLQG_LQG_PAST_STATIONARY) != (tab->stationary != NULL)
        || tab->on_error > TVLQG_LQG_ON_ERROR_HOLD
        || !TVLQG_FN(tvlqg_lqg_limits_sane)(tab)) {
        return TVLQG_ERR_CONFIG;
    }
    for (i = 0U; i < tab->n_delays; ++i) {
        if (tab->delays[i] > tab->d || (i > 0U && tab->delays[i] <= tab->delays[i - 1U])) {
            return TVLQG_ERR_CONFIG;
        }
    }
    if (tab->sensor_row[0] != 0U || tab->sensor_row[tab->sensors] != tab->rows) {
        return TVLQG_ERR_CONFIG;
    }
    for (i = 0U; i < tab->sensors; ++i) {
        if (tab->sensor_row[i + 1U] <= tab->sensor_row[i]) {
            return TVLQG_ERR_CONFIG;
        }
    }
    for (t = 0U; t < tab->steps; ++t) { /* no bits of sensors that do not exist */
        const size_t bytes = ((size_t)tab->sensors + 7U) / 8U;
        const uint32_t spare = (uint32_t)(bytes * 8U) - tab->sensors;
        if (spare > 0U && (tab->sched[(size_t)t * bytes + bytes - 1U] >> (8U - spare)) != 0U) {
            return TVLQG_ERR_CONFIG;
        }
    }
    if (!TVLQG_FN(tvlqg_lqg_limits_ok)(tab->x_bound, tab->n, 0)
        || !TVLQG_FN(tvlqg_lqg_limits_ok)(tab->u_bound, tab->m, 0)
        || !TVLQG_FN(tvlqg_lqg_limits_ok)(tab->gate, tab->sensors, 1)
        || TVLQG_FN(tvlqg_lqg_start_ok)(tab->x0, tab->n, tab->x_bound) != TVLQG_OK
        || (tab->d > 0U && TVLQG_FN(tvlqg_lqg_start_ok)(tab->u_past, tab->d * tab->m,
                                                        NULL) != TVLQG_OK)) {
        return TVLQG_ERR_CONFIG;
    }
    for (i = 0U; i < tab->d; ++i) { /* u_past[j][i] within u_bound[i] and the limits */
        if ((tab->u_bound != NULL
             && !TVLQG_FN(tvlqg_lqg_vector_ok)(tab->u_past + (size_t)i * tab->m, tab->m,
                                               tab->u_bound))
            || !TVLQG_FN(tvlqg_lqg_within)(tab, tab->u_past + (size_t)i * tab->m)) {
            return TVLQG_ERR_CONFIG;
        }
    }
    gated = TVLQG_FN(tvlqg_lqg_gated)(tab);
    if (tab->mode == TVLQG_LQG_PRECOMPUTED) {
        if (tab->K_off == NULL || tab->K_off[0] != 0U
            || (tab->K == NULL && tab->K_off[tab->steps] != 0U)) {
            return TVLQG_ERR_CONFIG;
        }
        for (t = 0U; t < tab->steps; ++t) {
            const uint32_t q = TVLQG_FN(tvlqg_lqg_rows_of)(tab, TVLQG_FN(tvlqg_lqg_on)(tab, t));
            if (tab->K_off[t + 1U] < tab->K_off[t]
                || tab->K_off[t + 1U] - tab->K_off[t] != tab->n * q) {
                return TVLQG_ERR_CONFIG;
            }
        }
        if (gated != 0U) {
            if (tab->S_off == NULL || tab->S_off[0] != 0U
                || (tab->S_inv == NULL && tab->S_off[tab->steps] != 0U)) {
                return TVLQG_ERR_CONFIG;
            }
            for (t = 0U; t < tab->steps; ++t) {
                const uint32_t c = TVLQG_FN(tvlqg_lqg_gate_values)(
                    tab, TVLQG_FN(tvlqg_lqg_on)(tab, t) & gated);
                if (tab->S_off[t + 1U] < tab->S_off[t] || tab->S_off[t + 1U] - tab->S_off[t] != c) {
                    return TVLQG_ERR_CONFIG;
                }
            }
        }
        if (tab->Abar != NULL || tab->Bbar != NULL || tab->phi2 != NULL || tab->rho != NULL
            || tab->Cbar != NULL || tab->g_var != NULL || tab->wv_cov != NULL) {
            return TVLQG_ERR_CONFIG; /* the noise model is the runtime mode's */
        }
    } else if (TVLQG_LQG_IS_RUNTIME(tab)) {
        const uint32_t copies = TVLQG_LQG_IS_PERIODIC(tab) ? tab->steps : 1U;
        if (tab->v_cov == NULL || tab->W == NULL || tab->P0 == NULL) {
            return TVLQG_ERR_CONFIG;
        }
        for (i = 0U; i < copies * tab->n * tab->n; ++i) {
            if (!TVLQG_IS_FINITE(tab->P0[i])) {
                return TVLQG_ERR_CONFIG;
            }
        }
        if (!TVLQG_FN(tvlqg_lqg_noise_ok)(tab)) {
            return TVLQG_ERR_CONFIG;
        }
    } else {
        return TVLQG_ERR_CONFIG;
    }
    if (tab->stationary != NULL) { /* the periodic tables past the horizon: one level, the
                                      same sizes, sensors, mode and pattern */
        const TVLQG_LQG_TABLES *st = tab->stationary;
        if (st->past_horizon != TVLQG_LQG_PAST_PERIODIC || st->stationary != NULL
            || st->n != tab->n || st->m != tab->m || st->d != tab->d
            || st->sensors != tab->sensors || st->rows != tab->rows || st->mode != tab->mode
            || st->information != tab->information || st->sensor_row == NULL) {
            return TVLQG_ERR_CONFIG;
        }
        for (i = 0U; i <= tab->sensors; ++i) {
            if (st->sensor_row[i] != tab->sensor_row[i]) {
                return TVLQG_ERR_CONFIG;
            }
        }
        return TVLQG_FN(tvlqg_lqg_check)(st);
    }
    return TVLQG_OK;
}

/* FNV-1a over the bytes of the pointers of s: the check word the step verifies. */
static uint32_t TVLQG_FN(tvlqg_lqg_mix)(uint32_t h, const void *p, size_t size)
{
    const unsigned char *b = (const unsigned char *)p;
    size_t i;
    for (i = 0U; i < size; ++i) {
        h = (uint32_t)((h ^ (uint32_t)b[i]) * 16777619UL);
    }
    return h;
}

static uint32_t TVLQG_FN(tvlqg_lqg_seal)(const TVLQG_LQG *s)
{
    uint32_t h = (uint32_t)(2166136261UL ^ TVLQG_LQG_MAGIC);
    h = TVLQG_FN(tvlqg_lqg_mix)(h, &s->tab, sizeof s->tab);
    h = TVLQG_FN(tvlqg_lqg_mix)(h, &s->u_hist, sizeof s->u_hist);
    h = TVLQG_FN(tvlqg_lqg_mix)(h, &s->xhat, sizeof s->xhat);
    h = TVLQG_FN(tvlqg_lqg_mix)(h, &s->P, sizeof s->P);
    h = TVLQG_FN(tvlqg_lqg_mix)(h, &s->work, sizeof s->work);
    h = TVLQG_FN(tvlqg_lqg_mix)(h, &s->idx, sizeof s->idx);
    return h;
}

/* Initialised (magic word) and sound: the check word matches, the tables' modes and sizes and
   the ring head are in range, so no index read from the instance can leave its buffers. */
static int TVLQG_FN(tvlqg_lqg_live)(const TVLQG_LQG *s)
{
    return s != NULL && s->magic == TVLQG_LQG_MAGIC;
}

static int TVLQG_FN(tvlqg_lqg_sound)(const TVLQG_LQG *s)
{
    const TVLQG_LQG_TABLES *tab = s->tab;
    if (tab == NULL || s->seal != TVLQG_FN(tvlqg_lqg_seal)(s) || s->xhat == NULL
        || s->work == NULL || s->idx == NULL) {
        return 0;
    }
    if ((tab->mode != TVLQG_LQG_PRECOMPUTED && !TVLQG_LQG_IS_RUNTIME(tab))
        || tab->information > TVLQG_LQG_CONTROL_FIRST
        || tab->past_horizon > TVLQG_LQG_PAST_STATIONARY || tab->sensors == 0U
        || tab->sensors > TVLQG_LQG_MAX_SENSORS || tab->n == 0U || tab->m == 0U
        || tab->steps == 0U) {
        return 0;
    }
    if (TVLQG_LQG_IS_PERIODIC(tab) ? s->phase >= tab->steps : s->phase != 0U) {
        return 0; /* the table index of the next step */
    }
    if ((tab->d == 0U) ? (s->head != 0U || s->u_hist != NULL)
                       : (s->head >= tab->d || s->u_hist == NULL)) {
        return 0;
    }
    return !TVLQG_LQG_IS_RUNTIME(tab) || s->P != NULL;
}

/* Offsets in the work buffer: u_k of the step, then the last applied input (kept between steps). */
static size_t TVLQG_FN(tvlqg_lqg_u_at)(const TVLQG_LQG_TABLES *tab)
{
    return (size_t)tab->rows + 2U * (size_t)tab->n;
}

static size_t TVLQG_FN(tvlqg_lqg_last_at)(const TVLQG_LQG_TABLES *tab)
{
    return TVLQG_FN(tvlqg_lqg_u_at)(tab) + (size_t)tab->m;
}

tvlqg_status TVLQG_FN(tvlqg_lqg_init_with)(TVLQG_LQG *s, const TVLQG_LQG_TABLES *tab,
                                           TVLQG_T *u_hist, TVLQG_T *xhat, TVLQG_T *P,
                                           TVLQG_T *work, uint32_t *idx, const TVLQG_T *x0,
                                           const TVLQG_T *u_past)
{
    tvlqg_status status;
    uint32_t i;
    const int runtime = (tab != NULL && TVLQG_LQG_IS_RUNTIME(tab));

    if (s == NULL) {
        return TVLQG_ERR_NULL;
    }
    s->tab = NULL;
    s->u_hist = NULL;
    s->xhat = NULL;
    s->P = NULL;
    s->work = NULL;
    s->idx = NULL;
    s->head = 0U;
    s->k = 0U;
    s->phase = 0U;
    s->magic = 0U;
    s->seal = 0U;
    if (tab == NULL || xhat == NULL || work == NULL) {
        return TVLQG_ERR_NULL;
    }
    status = TVLQG_FN(tvlqg_lqg_check)(tab);
    if (status != TVLQG_OK) {
        return status;
    }
    if ((tab->d > 0U && u_hist == NULL) || idx == NULL || (runtime && P == NULL)) {
        return TVLQG_ERR_NULL;
    }
    if (x0 != NULL) {
        status = TVLQG_FN(tvlqg_lqg_start_ok)(x0, tab->n, tab->x_bound);
        if (status != TVLQG_OK) {
            return status;
        }
    } else {
        x0 = tab->x0;
    }
    if (u_past != NULL && tab->d > 0U) {
        for (i = 0U; i < tab->d; ++i) {
            status = TVLQG_FN(tvlqg_lqg_start_ok)(u_past + (size_t)i * tab->m, tab->m,
                                                  tab->u_bound);
            if (status != TVLQG_OK) {
                return status;
            }
        }
        for (i = 0U; i < tab->d; ++i) {
            if (!TVLQG_FN(tvlqg_lqg_within)(tab, u_past + (size_t)i * tab->m)) {
                return TVLQG_ERR_LIMITS;
            }
        }
    } else {
        u_past = tab->u_past;
    }
    for (i = 0U; i < tab->n; ++i) {
        xhat[i] = x0[i];
    }
    for (i = 0U; i < tab->d * tab->m; ++i) {
        u_hist[i] = u_past[i];
    }
    for (i = 0U; i < tab->m; ++i) { /* the last applied input: u_{-1}, or zero clamped (d = 0) */
        work[TVLQG_FN(tvlqg_lqg_last_at)(tab) + i] =
            (tab->d > 0U) ? u_past[(size_t)(tab->d - 1U) * tab->m + i]
                          : TVLQG_FN(tvlqg_lqg_clamp)(tab, i, (TVLQG_T)0);
    }
    if (runtime) {
        for (i = 0U; i < tab->n * tab->n; ++i) {
            P[i] = tab->P0[i];
        }
        s->P = P;
    }
    s->u_hist = (tab->d > 0U) ? u_hist : NULL;
    s->xhat = xhat;
    s->work = work;
    s->idx = idx;
    s->tab = tab;
    s->seal = TVLQG_FN(tvlqg_lqg_seal)(s);
    s->magic = TVLQG_LQG_MAGIC;
    return TVLQG_OK;
}

tvlqg_status TVLQG_FN(tvlqg_lqg_init)(TVLQG_LQG *s, const TVLQG_LQG_TABLES *tab,
                                      TVLQG_T *u_hist, TVLQG_T *xhat, TVLQG_T *P,
                                      TVLQG_T *work, uint32_t *idx)
{
    return TVLQG_FN(tvlqg_lqg_init_with)(s, tab, u_hist, xhat, P, work, idx, NULL, NULL);
}

uint32_t TVLQG_FN(tvlqg_lqg_sensors_next)(const TVLQG_LQG *s)
{
    const TVLQG_LQG_TABLES *tab;
    if (!TVLQG_FN(tvlqg_lqg_live)(s) || !TVLQG_FN(tvlqg_lqg_sound)(s)) {
        return 0U;
    }
    tab = s->tab;
    if (TVLQG_LQG_IS_PERIODIC(tab)) {
        return TVLQG_FN(tvlqg_lqg_on)(tab, s->phase);
    }
    if (s->k >= tab->steps) {
        return (tab->past_horizon == TVLQG_LQG_PAST_HOLD)
               ? TVLQG_FN(tvlqg_lqg_on)(tab, tab->steps - 1U) : 0U;
    }
    return TVLQG_FN(tvlqg_lqg_on)(tab, s->k);
}

uint32_t TVLQG_FN(tvlqg_lqg_step_index)(const TVLQG_LQG *s)
{
    return (TVLQG_FN(tvlqg_lqg_live)(s) && TVLQG_FN(tvlqg_lqg_sound)(s)) ? s->k : 0U;
}

/* The register update in the family's one CRC-32 routine (tvlqg_crc32 of tvlqg_status.h, zlib's
   convention: its value is the register inverted), byte by byte in little-endian order. */
uint32_t TVLQG_FN(tvlqg_lqg_crc32)(uint32_t crc, const void *data, size_t count, uint32_t size)
{
    const unsigned char *bytes = (const unsigned char *)data;
    const uint32_t one = 1U;
    unsigned char low;
    size_t e;
    uint32_t i, z = crc ^ TVLQG_LQG_CRC32_INIT;
    (void)memcpy(&low, &one, 1U); /* 1 on a little-endian target */
    for (e = 0U; e < count; ++e) {
        for (i = 0U; i < size; ++i) {
            z = tvlqg_crc32(z, &bytes[e * size + ((low == 1U) ? i : size - 1U - i)], 1U);
        }
    }
    return z ^ TVLQG_LQG_CRC32_INIT;
}

/* Xg = P + xhat xhat' [n][n], then Pb = Xg Cbar_r' [n][q] for the q rows r (runtime mode with
   Cbar: the second moment of x the multiplicative sensor noise scales). */
static void TVLQG_FN(tvlqg_lqg_moment)(const TVLQG_LQG *s, const uint32_t *r, uint32_t q,
                                       TVLQG_T *Xg, TVLQG_T *Pb)
{
    const uint32_t n = s->tab->n;
    uint32_t i, l, a;
    for (i = 0U; i < n; ++i) {
        for (l = 0U; l < n; ++l) {
            Xg[(size_t)i * n + l] = s->P[(size_t)i * n + l] + s->xhat[i] * s->xhat[l];
        }
    }
    for (i = 0U; i < n; ++i) {
        for (a = 0U; a < q; ++a) {
            TVLQG_T acc = (TVLQG_T)0;
            for (l = 0U; l < n; ++l) {
                acc += Xg[(size_t)i * n + l] * s->tab->Cbar[(size_t)r[a] * n + l];
            }
            Pb[(size_t)i * q + a] = acc;
        }
    }
}

/* sum_i Cbar[ra][i] Pb[i][b] (Pb of row stride q). */
static TVLQG_T TVLQG_FN(tvlqg_lqg_cbar_dot)(const TVLQG_LQG_TABLES *tab, uint32_t ra,
                                            const TVLQG_T *Pb, uint32_t q, uint32_t b)
{
    TVLQG_T acc = (TVLQG_T)0;
    uint32_t i;
    for (i = 0U; i < tab->n; ++i) {
        acc += tab->Cbar[(size_t)ra * tab->n + i] * Pb[(size_t)i * q + b];
    }
    return acc;
}

/* Step 2 of the file doc (runtime mode, q > 0 used rows): Pc, S (factored), G (control first)
   and the gain K [n][q] (K = Pc S^{-1} or G S^{-1}); Xg [n][n] is scratch (with Cbar). */
static tvlqg_status TVLQG_FN(tvlqg_lqg_gain)(const TVLQG_LQG *s, const TVLQG_T *A,
                                             uint32_t used, uint32_t q, TVLQG_T *Pc,
                                             TVLQG_T *S, TVLQG_T *G, TVLQG_T *K, TVLQG_T *Xg)
{
    const TVLQG_LQG_TABLES *tab = s->tab;
    const uint32_t n = tab->n;
    const uint32_t *r = s->idx;
    const TVLQG_T *P = s->P;
    const int control_first = (tab->information == TVLQG_LQG_CONTROL_FIRST);
    uint32_t i, j, a, b, at = 0U;
    size_t voff = 0U;

    for (i = 0U; i < n; ++i) { /* Pc = P C_r' */
        for (a = 0U; a < q; ++a) {
            TVLQG_T acc = (TVLQG_T)0;
            for (j = 0U; j < n; ++j) {
                acc += P[(size_t)i * n + j] * tab->C[(size_t)r[a] * n + j];
            }
            Pc[(size_t)i * q + a] = acc;
        }
    }
    for (a = 0U; a < q; ++a) { /* S = C_r Pc, lower triangle */
        for (b = 0U; b <= a; ++b) {
            TVLQG_T acc = (TVLQG_T)0;
            for (i = 0U; i < n; ++i) {
                acc += tab->C[(size_t)r[a] * n + i] * Pc[(size_t)i * q + b];
            }
            S[(size_t)a * q + b] = acc;
        }
    }
    if (tab->Cbar != NULL) { /* Pb = (P + xhat xhat') Cbar_r' in K (free until the solve) */
        TVLQG_FN(tvlqg_lqg_moment)(s, r, q, Xg, K);
    }
    for (j = 0U; j < tab->sensors; ++j) { /* + the noise blocks of the used sensors */
        const uint32_t qj = (uint32_t)tab->sensor_row[j + 1U] - (uint32_t)tab->sensor_row[j];
        if (((used >> j) & 1U) != 0U) {
            const TVLQG_T *V = tab->v_cov + voff;
            const int mult = tab->g_var != NULL && tab->g_var[j] != (TVLQG_T)0;
            for (a = 0U; a < qj; ++a) {
                for (b = 0U; b <= a; ++b) {
                    TVLQG_T *e = &S[(size_t)(at + a) * q + at + b];
                    if (mult) { /* + g_var_j Cbar_j (P + xhat xhat') Cbar_j' */
                        *e = *e + tab->g_var[j]
                             * TVLQG_FN(tvlqg_lqg_cbar_dot)(tab, r[at + a], K, q, at + b);
                    }
                    *e = *e + V[(size_t)a * qj + b];
                }
            }
            at += qj;
        }
        voff += (size_t)qj * qj;
    }
    if (control_first) { /* G = A Pc (+ M_r: the wv_cov columns of the used rows) */
        for (i = 0U; i < n; ++i) {
            for (a = 0U; a < q; ++a) {
                TVLQG_T acc = (TVLQG_T)0;
                for (j = 0U; j < n; ++j) {
                    acc += A[(size_t)i * n + j] * Pc[(size_t)j * q + a];
                }
                if (tab->wv_cov != NULL) {
                    acc = acc + tab->wv_cov[(size_t)i * tab->rows + r[a]];
                }
                G[(size_t)i * q + a] = acc;
            }
        }
    }
    if (TVLQG_FN(tvlqg_ldl_factor)(S, q) != TVLQG_OK) {
        return TVLQG_ERR_SINGULAR;
    }
    for (i = 0U; i < n; ++i) {
        const TVLQG_T *src = control_first ? G + (size_t)i * q : Pc + (size_t)i * q;
        TVLQG_T *Ki = K + (size_t)i * q;
        for (a = 0U; a < q; ++a) {
            Ki[a] = src[a];
        }
        TVLQG_FN(tvlqg_ldl_solve)(S, q, Ki);
    }
    return TVLQG_OK;
}

/* The pieces of one step: the plant data of step t and the work buffer's parts. */
typedef struct {
    const TVLQG_T *A, *B, *wm, *W, *Kt;
    const TVLQG_T *Ab, *Bb, *phi2, *rho; /* multiplicative plant noise (runtime; NULL: none) */
    TVLQG_T *e, *xf, *xn, *Pc, *S, *K, *G, *T1, *Pf, *Pn;
    TVLQG_T *av; /* a = Abar x + sum_i Bbar_i u_{k-i} of the prediction (over Pc) */
    uint32_t q;   /* rows used */
    uint32_t col; /* columns of the step's stored gain (precomputed) */
} TVLQG_FN(tvlqg_lqg_parts);

/* sum_a K_i,a e_a of the used rows: K[i*q + a] (runtime) or Kt[i*col + cols[a]] (precomputed) */
static TVLQG_T TVLQG_FN(tvlqg_lqg_correction)(const TVLQG_LQG *s,
                                              const TVLQG_FN(tvlqg_lqg_parts) *c, uint32_t i)
{
    const uint32_t *cols = s->idx + s->tab->rows;
    TVLQG_T acc = (TVLQG_T)0;
    uint32_t a;
    for (a = 0U; a < c->q; ++a) {
        const TVLQG_T g = TVLQG_LQG_IS_RUNTIME(s->tab)
                          ? c->K[(size_t)i * c->q + a] : c->Kt[(size_t)i * c->col + cols[a]];
        acc += g * c->e[a];
    }
    return acc;
}

/* Step 5 into c->xn from the estimate x and u_k = u, with the rows' correction if with_rows;
   1 if every xn_i is finite and within x_bound. */
static int TVLQG_FN(tvlqg_lqg_predict)(const TVLQG_LQG *s, const TVLQG_FN(tvlqg_lqg_parts) *c,
                                       const TVLQG_T *x, const TVLQG_T *u, int with_rows)
{
    const TVLQG_LQG_TABLES *tab = s->tab;
    const uint32_t n = tab->n, m = tab->m, d = tab->d;
    uint32_t i, j, b, del;
    for (i = 0U; i < n; ++i) {
        TVLQG_T ax = (TVLQG_T)0, bu = (TVLQG_T)0, v;
        for (j = 0U; j < n; ++j) {
            ax += c->A[(size_t)i * n + j] * x[j];
        }
        for (del = 0U; del < tab->n_delays; ++del) {
            const uint32_t lag = tab->delays[del];
            const TVLQG_T *Bs = c->B + ((size_t)del * n + i) * m;
            const TVLQG_T *us = (lag == 0U) ? u
                                : s->u_hist + (size_t)((s->head + d - lag) % d) * m;
            for (b = 0U; b < m; ++b) {
                bu += Bs[b] * us[b];
            }
        }
        v = ax + bu;
        if (c->wm != NULL) {
            v = v + c->wm[i];
        }
        if (with_rows) {
            v = v + TVLQG_FN(tvlqg_lqg_correction)(s, c, i);
        }
        c->xn[i] = v;
    }
    for (i = 0U; i < n && c->Ab != NULL; ++i) { /* a: the factor of nu_k in x_{k+1} */
        TVLQG_T ax = (TVLQG_T)0, bu = (TVLQG_T)0;
        for (j = 0U; j < n; ++j) {
            ax += c->Ab[(size_t)i * n + j] * x[j];
        }
        for (del = 0U; del < tab->n_delays; ++del) {
            const uint32_t lag = tab->delays[del];
            const TVLQG_T *Bs = c->Bb + ((size_t)del * n + i) * m;
            const TVLQG_T *us = (lag == 0U) ? u
                                : s->u_hist + (size_t)((s->head + d - lag) % d) * m;
            for (b = 0U; b < m; ++b) {
                bu += Bs[b] * us[b];
            }
        }
        c->av[i] = ax + bu;
    }
    return TVLQG_FN(tvlqg_lqg_vector_ok)(c->xn, n, tab->x_bound);
}

/* T1_lj = sum_c X_lc M_jc (T1 = X M'). */
static void TVLQG_FN(tvlqg_lqg_times_t)(uint32_t n, const TVLQG_T *X, const TVLQG_T *M,
                                        TVLQG_T *T1)
{
    uint32_t i, j, l;
    for (i = 0U; i < n; ++i) {
        for (j = 0U; j < n; ++j) {
            TVLQG_T acc = (TVLQG_T)0;
            for (l = 0U; l < n; ++l) {
                acc += X[(size_t)i * n + l] * M[(size_t)j * n + l];
            }
            T1[(size_t)i * n + j] = acc;
        }
    }
}

/* Step 6 into c->Pn from X (Pf or P), with the multiplicative terms of c->Ab (and c->av from
   step 5), minus K G' if with_rows; 1 if every entry is finite. */
static int TVLQG_FN(tvlqg_lqg_cov_predict)(const TVLQG_LQG *s,
                                           const TVLQG_FN(tvlqg_lqg_parts) *c, const TVLQG_T *X,
                                           int with_rows)
{
    const uint32_t n = s->tab->n;
    const int mult = (c->Ab != NULL);
    uint32_t i, j, l, a;
    int ok = 1;
    TVLQG_FN(tvlqg_lqg_times_t)(n, X, c->A, c->T1);
    for (i = 0U; i < n; ++i) {
        for (j = 0U; j <= i; ++j) {
            TVLQG_T acc = (TVLQG_T)0;
            for (l = 0U; l < n; ++l) {
                acc += c->A[(size_t)i * n + l] * c->T1[(size_t)l * n + j];
            }
            c->Pn[(size_t)i * n + j] = acc + c->W[(size_t)i * n + j];
        }
    }
    if (mult) { /* T1 = X Abar' */
        TVLQG_FN(tvlqg_lqg_times_t)(n, X, c->Ab, c->T1);
    }
    for (i = 0U; i < n; ++i) {
        for (j = 0U; j <= i; ++j) {
            TVLQG_T v = c->Pn[(size_t)i * n + j];
            if (mult) { /* + phi2 (Abar X Abar' + a a') + a rho' + rho a' */
                TVLQG_T ab = (TVLQG_T)0;
                for (l = 0U; l < n; ++l) {
                    ab += c->Ab[(size_t)i * n + l] * c->T1[(size_t)l * n + j];
                }
                v = v + c->phi2[0] * (ab + c->av[i] * c->av[j]);
                if (c->rho != NULL) {
                    v = v + c->av[i] * c->rho[j];
                    v = v + c->rho[i] * c->av[j];
                }
            }
            if (with_rows) {
                TVLQG_T kg = (TVLQG_T)0;
                for (a = 0U; a < c->q; ++a) {
                    kg += c->K[(size_t)i * c->q + a] * c->G[(size_t)j * c->q + a];
                }
                v = v - kg;
            }
            if (!TVLQG_IS_FINITE(v)) {
                ok = 0;
            }
            c->Pn[(size_t)i * n + j] = v;
            c->Pn[(size_t)j * n + i] = v;
        }
    }
    return ok;
}

/* The prior of a step of table index t: x = x0 and (runtime mode) P = P0 (periodic: P0[t]). */
static void TVLQG_FN(tvlqg_lqg_prior)(const TVLQG_LQG *s, TVLQG_T *x, TVLQG_T *P, uint32_t t)
{
    const TVLQG_LQG_TABLES *tab = s->tab;
    uint32_t i;
    for (i = 0U; i < tab->n; ++i) {
        x[i] = tab->x0[i];
    }
    if (TVLQG_LQG_IS_RUNTIME(tab)) {
        const size_t nn = (size_t)tab->n * tab->n;
        const TVLQG_T *P0 = tab->P0 + (TVLQG_LQG_IS_PERIODIC(tab) ? (size_t)t * nn : 0U);
        for (i = 0U; i < nn; ++i) {
            P[i] = P0[i];
        }
    }
}

/* The table index of the step after the one of index t (periodic; else 0, unused). */
static uint32_t TVLQG_FN(tvlqg_lqg_next_phase)(const TVLQG_LQG_TABLES *tab, uint32_t t)
{
    if (!TVLQG_LQG_IS_PERIODIC(tab)) {
        return 0U;
    }
    return (t + 1U >= tab->steps) ? 0U : t + 1U;
}

/* The estimate at the step's entry: xhat in range and (runtime mode) P finite. */
static int TVLQG_FN(tvlqg_lqg_estimate_ok)(const TVLQG_LQG *s)
{
    const TVLQG_LQG_TABLES *tab = s->tab;
    if (!TVLQG_FN(tvlqg_lqg_vector_ok)(s->xhat, tab->n, tab->x_bound)) {
        return 0;
    }
    if (TVLQG_LQG_IS_RUNTIME(tab)) {
        uint32_t i;
        for (i = 0U; i < tab->n * tab->n; ++i) {
            if (!TVLQG_IS_FINITE(s->P[i])) {
                return 0;
            }
        }
    }
    return 1;
}

/* u_k over the ring's oldest row, head and k advance (k saturating). */
static void TVLQG_FN(tvlqg_lqg_tick)(TVLQG_LQG *s, const TVLQG_T *u)
{
    const uint32_t d = s->tab->d, m = s->tab->m;
    TVLQG_T *last = s->work + TVLQG_FN(tvlqg_lqg_last_at)(s->tab);
    uint32_t i;
    for (i = 0U; i < m; ++i) {
        last[i] = u[i];
    }
    if (d > 0U) {
        for (i = 0U; i < m; ++i) {
            s->u_hist[(size_t)s->head * m + i] = u[i];
        }
        s->head = (s->head + 1U == d) ? 0U : s->head + 1U;
    }
    if (s->k != UINT32_MAX) {
        s->k += 1U;
    }
    s->phase = TVLQG_FN(tvlqg_lqg_next_phase)(s->tab, s->phase); /* wraps: no saturation */
    if (s->tab->past_horizon == TVLQG_LQG_PAST_STATIONARY && s->k >= s->tab->steps) {
        s->tab = s->tab->stationary; /* the horizon: hand over to the periodic tables */
        s->phase = 0U;
        s->seal = TVLQG_FN(tvlqg_lqg_seal)(s);
    }
}

/* Step 7: xhat = xn, P = Pn, then the tick. */
static void TVLQG_FN(tvlqg_lqg_commit)(TVLQG_LQG *s, const TVLQG_FN(tvlqg_lqg_parts) *c,
                                       const TVLQG_T *u)
{
    const TVLQG_LQG_TABLES *tab = s->tab;
    uint32_t i;
    for (i = 0U; i < tab->n; ++i) {
        s->xhat[i] = c->xn[i];
    }
    if (TVLQG_LQG_IS_RUNTIME(tab)) {
        for (i = 0U; i < tab->n * tab->n; ++i) {
            s->P[i] = c->Pn[i];
        }
    }
    TVLQG_FN(tvlqg_lqg_tick)(s, u);
}

/* The fallback input (tables.on_error): zero, or the last applied input if it is finite, clamped. */
static void TVLQG_FN(tvlqg_lqg_fallback_input)(const TVLQG_LQG *s, TVLQG_T *u)
{
    const TVLQG_LQG_TABLES *tab = s->tab;
    const TVLQG_T *last = s->work + TVLQG_FN(tvlqg_lqg_last_at)(tab);
    uint32_t i;
    for (i = 0U; i < tab->m; ++i) {
        TVLQG_T v = (TVLQG_T)0;
        if (tab->on_error == TVLQG_LQG_ON_ERROR_HOLD && TVLQG_IS_FINITE(last[i])) {
            v = last[i];
        }
        u[i] = TVLQG_FN(tvlqg_lqg_clamp)(tab, i, v);
    }
}

/* The fallback of an error status on a valid instance: the fallback input output and pushed,
   the estimate predicted with it and without readings (TVLQG_ERR_SINGULAR: the prior), k
   advances. */
static tvlqg_status TVLQG_FN(tvlqg_lqg_fallback)(TVLQG_LQG *s, TVLQG_FN(tvlqg_lqg_parts) *c,
                                                 TVLQG_T *u, tvlqg_status status, uint32_t info,
                                                 uint32_t *flags)
{
    const TVLQG_LQG_TABLES *tab = s->tab;
    int ok = 0;
    TVLQG_FN(tvlqg_lqg_fallback_input)(s, u);
    info = TVLQG_LQG_INFO_FALLBACK | (info & (TVLQG_LQG_INFO_HOLD | TVLQG_LQG_INFO_RESET));
    c->q = 0U;
    if (status != TVLQG_ERR_SINGULAR) {
        ok = TVLQG_FN(tvlqg_lqg_predict)(s, c, s->xhat, u, 0);
        if (ok && TVLQG_LQG_IS_RUNTIME(tab)) {
            ok = TVLQG_FN(tvlqg_lqg_cov_predict)(s, c, s->P, 0);
        }
    }
    if (!ok) {
        TVLQG_FN(tvlqg_lqg_prior)(s, c->xn, c->Pn, TVLQG_FN(tvlqg_lqg_next_phase)(tab, s->phase));
        info |= TVLQG_LQG_INFO_RESET;
    }
    TVLQG_FN(tvlqg_lqg_commit)(s, c, u);
    *flags = info;
    return status;
}

/* Step 1b: candidate sensors whose NIS exceeds their threshold are dropped (their rows, columns
   and innovations removed, order kept); TVLQG_ERR_SINGULAR if an S_j is not positive definite. */
static tvlqg_status TVLQG_FN(tvlqg_lqg_gate)(const TVLQG_LQG *s, TVLQG_FN(tvlqg_lqg_parts) *c,
                                             uint32_t t, uint32_t on, uint32_t *used,
                                             uint32_t *info)
{
    const TVLQG_LQG_TABLES *tab = s->tab;
    const uint32_t n = tab->n;
    const int runtime = TVLQG_LQG_IS_RUNTIME(tab);
    uint32_t *rows = s->idx, *cols = s->idx + tab->rows;
    const TVLQG_T *Si = NULL;
    uint32_t j, a, b, i, l, at = 0U, out = 0U;
    size_t voff = 0U;

    if (!runtime && tab->S_inv != NULL && tab->S_off != NULL) {
        Si = tab->S_inv + tab->S_off[t];
    }
    for (j = 0U; j < tab->sensors; ++j) {
        const uint32_t qj = (uint32_t)tab->sensor_row[j + 1U] - (uint32_t)tab->sensor_row[j];
        const int gated = tab->gate != NULL && tab->gate[j] > (TVLQG_T)0;
        if (((on >> j) & 1U) != 0U && ((*used >> j) & 1U) != 0U) {
            const TVLQG_T *e = c->e + at;
            TVLQG_T nis = (TVLQG_T)0;
            if (gated && !runtime) {
                for (a = 0U; a < qj; ++a) {
                    TVLQG_T w = (TVLQG_T)0;
                    for (b = 0U; b < qj; ++b) {
                        const uint32_t hi = (a > b) ? a : b, lo = (a > b) ? b : a;
                        w += Si[TVLQG_FN(tvlqg_lqg_tri)(hi) + lo] * e[b];
                    }
                    nis += e[a] * w;
                }
            } else if (gated) { /* S_j = C_j P C_j' [+ g_var_j Cbar_j Xg Cbar_j'] + V_j; Pc, S
                                   and K hold Pc_j, S_j, x (G: Pb, T1: Xg) */
                const TVLQG_T *V = tab->v_cov + voff;
                const int mult = tab->g_var != NULL && tab->g_var[j] != (TVLQG_T)0;
                if (mult) {
                    TVLQG_FN(tvlqg_lqg_moment)(s, rows + at, qj, c->T1, c->G);
                }
                for (i = 0U; i < n; ++i) {
                    for (a = 0U; a < qj; ++a) {
                        TVLQG_T acc = (TVLQG_T)0;
                        for (l = 0U; l < n; ++l) {
                            acc += s->P[(size_t)i * n + l] * tab->C[(size_t)rows[at + a] * n + l];
                        }
                        c->Pc[(size_t)i * qj + a] = acc;
                    }
                }
                for (a = 0U; a < qj; ++a) {
                    for (b = 0U; b <= a; ++b) {
                        TVLQG_T acc = (TVLQG_T)0;
                        for (i = 0U; i < n; ++i) {
                            acc += tab->C[(size_t)rows[at + a] * n + i] * c->Pc[(size_t)i * qj + b];
                        }
                        if (mult) {
                            acc = acc + tab->g_var[j]
                                  * TVLQG_FN(tvlqg_lqg_cbar_dot)(tab, rows[at + a], c->G, qj, b);
                        }
                        c->S[(size_t)a * qj + b] = acc + V[(size_t)a * qj + b];
                    }
                }
                if (TVLQG_FN(tvlqg_ldl_factor)(c->S, qj) != TVLQG_OK) {
                    return TVLQG_ERR_SINGULAR;
                }
                for (a = 0U; a < qj; ++a) {
                    c->K[a] = e[a];
                }
                TVLQG_FN(tvlqg_ldl_solve)(c->S, qj, c->K);
                for (a = 0U; a < qj; ++a) {
                    nis += e[a] * c->K[a];
                }
            }
            if (gated && !(nis <= tab->gate[j])) { /* an outlier (NaN NIS too) */
                *used &= ~((uint32_t)1U << j);
                *info |= TVLQG_LQG_INFO_OUTLIER;
            } else {
                for (a = 0U; a < qj; ++a) { /* out <= at: the copy moves rows down */
                    rows[out + a] = rows[at + a];
                    cols[out + a] = cols[at + a];
                    c->e[out + a] = c->e[at + a];
                }
                out += qj;
            }
            at += qj;
        }
        if (gated && ((on >> j) & 1U) != 0U && Si != NULL) {
            Si += TVLQG_FN(tvlqg_lqg_tri)(qj);
        }
        voff += (size_t)qj * qj;
    }
    c->q = out;
    return TVLQG_OK;
}

/* Steps 0-7 of the file doc (have_out: u_out is not NULL; track: u_k is u_ext, not the law's);
   *flags = the info bits. */
static tvlqg_status TVLQG_FN(tvlqg_lqg_advance)(TVLQG_LQG *s, const TVLQG_T *y, uint32_t valid,
                                                int have_out, int track, const TVLQG_T *u_ext,
                                                TVLQG_T *u, uint32_t *flags)
{
    const TVLQG_LQG_TABLES *tab = s->tab;
    const uint32_t n = tab->n, m = tab->m, d = tab->d, p = tab->rows, vary = tab->varying;
    const int runtime = TVLQG_LQG_IS_RUNTIME(tab);
    const int control_first = (tab->information == TVLQG_LQG_CONTROL_FIRST);
    uint32_t t, on, used, info = 0U, q = 0U, col = 0U, i, j, a, b;
    uint32_t *rows = s->idx, *cols = s->idx + p;
    tvlqg_status status = TVLQG_OK;
    TVLQG_FN(tvlqg_lqg_parts) c;
    const TVLQG_T *Kx, *Ku, *k_off;
    int ok;

    if (TVLQG_LQG_IS_PERIODIC(tab)) { /* one period for ever: the phase's data, the law once */
        t = s->phase;
    } else if (s->k >= tab->steps) {
        if (tab->past_horizon != TVLQG_LQG_PAST_HOLD) { /* no plant data: time only */
            TVLQG_FN(tvlqg_lqg_fallback_input)(s, u);
            TVLQG_FN(tvlqg_lqg_tick)(s, u);
            *flags = TVLQG_LQG_INFO_FALLBACK;
            return TVLQG_ERR_PAST_HORIZON;
        }
        t = tab->steps - 1U;
        info |= TVLQG_LQG_INFO_HOLD;
    } else {
        t = s->k;
    }
    c.e = s->work;
    c.xf = c.e + p;
    c.xn = c.xf + n;
    c.Pc = c.S = c.K = c.G = c.T1 = c.Pf = c.Pn = NULL;
    c.W = c.Kt = NULL;
    c.Ab = c.Bb = c.phi2 = c.rho = NULL;
    c.av = NULL;
    c.q = 0U;
    c.col = 0U;
    if (runtime) {
        c.Pc = c.xn + n + 2U * (size_t)m;
        c.S = c.Pc + (size_t)n * p;
        c.K = c.S + (size_t)p * p;
        c.G = c.K + (size_t)n * p;
        c.T1 = c.G + (size_t)n * p;
        c.Pf = c.T1 + (size_t)n * n;
        c.Pn = c.Pf + (size_t)n * n;
        c.W = TVLQG_FN(tvlqg_lqg_at)(tab->W, vary, TVLQG_LQG_TV_W, t, (size_t)n * n);
        if (tab->Abar != NULL) {
            c.Ab = TVLQG_FN(tvlqg_lqg_at)(tab->Abar, vary, TVLQG_LQG_TV_ABAR, t, (size_t)n * n);
            c.Bb = (tab->Bbar != NULL)
                   ? TVLQG_FN(tvlqg_lqg_at)(tab->Bbar, vary, TVLQG_LQG_TV_BBAR, t,
                                            (size_t)tab->n_delays * n * m)
                   : NULL;
            c.phi2 = TVLQG_FN(tvlqg_lqg_at)(tab->phi2, vary, TVLQG_LQG_TV_PHI2, t, 1U);
            c.rho = (tab->rho != NULL)
                    ? TVLQG_FN(tvlqg_lqg_at)(tab->rho, vary, TVLQG_LQG_TV_RHO, t, (size_t)n)
                    : NULL;
            c.av = c.Pc; /* n <= n * rows scalars; Pc is dead once the prediction starts */
        }
    } else {
        c.Kt = (tab->K != NULL) ? tab->K + tab->K_off[t] : NULL;
    }
    c.A = TVLQG_FN(tvlqg_lqg_at)(tab->A, vary, TVLQG_LQG_TV_A, t, (size_t)n * n);
    c.B = (tab->n_delays > 0U)
          ? TVLQG_FN(tvlqg_lqg_at)(tab->B, vary, TVLQG_LQG_TV_B, t, (size_t)tab->n_delays * n * m)
          : NULL;
    c.wm = (tab->w_mean != NULL)
           ? TVLQG_FN(tvlqg_lqg_at)(tab->w_mean, vary, TVLQG_LQG_TV_W_MEAN, t, (size_t)n) : NULL;

    Kx = tab->Kx + (TVLQG_LQG_IS_PERIODIC(tab) ? 0U : (size_t)t * m * n);
    Ku = (d > 0U) ? tab->Ku + (TVLQG_LQG_IS_PERIODIC(tab) ? 0U : (size_t)t * d * m * m) : NULL;
    k_off = (tab->k_off != NULL)
            ? tab->k_off + (TVLQG_LQG_IS_PERIODIC(tab) ? 0U : (size_t)t * m) : NULL;
    if (!TVLQG_FN(tvlqg_lqg_estimate_ok)(s)) { /* 0. never keep a bad estimate */
        TVLQG_FN(tvlqg_lqg_prior)(s, s->xhat, s->P, t);
        info |= TVLQG_LQG_INFO_RESET;
    }
    on = TVLQG_FN(tvlqg_lqg_on)(tab, t);
    if (!have_out || (track && u_ext == NULL)) {
        status = TVLQG_ERR_NULL;
    } else if (track && !TVLQG_FN(tvlqg_lqg_vector_ok)(u_ext, m, NULL)) {
        status = TVLQG_ERR_NONFINITE_ARG;
    } else if (tab->sensors < 32U && (valid >> tab->sensors) != 0U) {
        status = TVLQG_ERR_MASK;
    } else if (y == NULL && (on & valid) != 0U) {
        status = TVLQG_ERR_NULL;
    }
    if (status != TVLQG_OK) {
        return TVLQG_FN(tvlqg_lqg_fallback)(s, &c, u, status, info, flags);
    }
    used = on & valid;
    for (j = 0U; j < tab->sensors; ++j) { /* 1. candidate sensors and rows (and gain columns) */
        const uint32_t r0 = tab->sensor_row[j], r1 = tab->sensor_row[j + 1U];
        if (((on >> j) & 1U) == 0U) {
            continue;
        }
        if (((used >> j) & 1U) != 0U) {
            for (i = r0; i < r1; ++i) {
                if (!TVLQG_IS_FINITE(y[i])) {
                    used &= ~((uint32_t)1U << j);
                    info |= TVLQG_LQG_INFO_NONFINITE;
                    break;
                }
            }
        }
        if (((used >> j) & 1U) != 0U) {
            for (i = r0; i < r1; ++i) {
                rows[q] = i;
                cols[q] = col + (i - r0);
                ++q;
            }
        }
        col += r1 - r0;
    }
    c.col = col;
    for (a = 0U; a < q; ++a) { /* innovations */
        TVLQG_T acc = (TVLQG_T)0;
        for (j = 0U; j < n; ++j) {
            acc += tab->C[(size_t)rows[a] * n + j] * s->xhat[j];
        }
        c.e[a] = y[rows[a]] - acc;
    }
    c.q = q;
    if (tab->gate != NULL && q > 0U) { /* 1b. the gate */
        status = TVLQG_FN(tvlqg_lqg_gate)(s, &c, t, on, &used, &info);
        if (status != TVLQG_OK) {
            return TVLQG_FN(tvlqg_lqg_fallback)(s, &c, u, status, info, flags);
        }
    }
    if (runtime && c.q > 0U) { /* 2. the gain of the used rows */
        status = TVLQG_FN(tvlqg_lqg_gain)(s, c.A, used, c.q, c.Pc, c.S, c.G, c.K, c.T1);
        if (status != TVLQG_OK) {
            return TVLQG_FN(tvlqg_lqg_fallback)(s, &c, u, status, info, flags);
        }
    }
    if (!control_first && c.q > 0U) { /* 3. the filtered estimate */
        for (i = 0U; i < n; ++i) {
            c.xf[i] = s->xhat[i] + TVLQG_FN(tvlqg_lqg_correction)(s, &c, i);
        }
        if (!TVLQG_FN(tvlqg_lqg_vector_ok)(c.xf, n, tab->x_bound)) { /* drop the correction */
            c.q = 0U;
            used = 0U;
            info |= TVLQG_LQG_INFO_RESET;
        }
    }
    if (control_first || c.q == 0U) {
        for (i = 0U; i < n; ++i) {
            c.xf[i] = s->xhat[i];
        }
    }
    if (used != on) {
        info |= TVLQG_LQG_INFO_MISSED;
        if (!runtime) {
            info |= TVLQG_LQG_INFO_DEGRADED;
        }
    }
    if (runtime) {
        for (i = 0U; i < n; ++i) {
            for (j = 0U; j <= i; ++j) {
                TVLQG_T v = s->P[(size_t)i * n + j];
                if (!control_first && c.q > 0U) {
                    TVLQG_T acc = (TVLQG_T)0;
                    for (a = 0U; a < c.q; ++a) {
                        acc += c.K[(size_t)i * c.q + a] * c.Pc[(size_t)j * c.q + a];
                    }
                    v = v - acc;
                }
                c.Pf[(size_t)i * n + j] = v;
                c.Pf[(size_t)j * n + i] = v;
            }
        }
    }
    ok = 1;
    for (i = 0U; i < m && track; ++i) { /* 4. (track) the input chosen outside, as given */
        u[i] = u_ext[i];
    }
    for (i = 0U; i < m && !track; ++i) { /* 4. the law */
        const TVLQG_T *kx = Kx + (size_t)i * n;
        TVLQG_T acc = (TVLQG_T)0;
        for (j = 0U; j < n; ++j) {
            acc += kx[j] * c.xf[j];
        }
        for (j = 0U; j < d; ++j) {
            const TVLQG_T *ku = Ku + ((size_t)j * m + i) * m;
            const TVLQG_T *ur = s->u_hist + (size_t)((s->head + j) % d) * m;
            for (b = 0U; b < m; ++b) {
                acc += ku[b] * ur[b];
            }
        }
        if (k_off != NULL) {
            acc = acc + k_off[i];
        }
        u[i] = -acc;
        if (!TVLQG_IS_FINITE(u[i])) {
            ok = 0;
        }
    }
    if (!ok) {
        return TVLQG_FN(tvlqg_lqg_fallback)(s, &c, u, TVLQG_ERR_NONFINITE_RESULT, info, flags);
    }
    for (i = 0U; i < m && !track; ++i) { /* 4b. clamp, then push (and predict) */
        const TVLQG_T v = TVLQG_FN(tvlqg_lqg_clamp)(tab, i, u[i]);
        if (v != u[i]) {
            info |= TVLQG_LQG_INFO_CLAMPED;
        }
        u[i] = v;
    }
    /* 5. the prediction */
    ok = TVLQG_FN(tvlqg_lqg_predict)(s, &c, c.xf, u, control_first && c.q > 0U);
    if (!ok && control_first && c.q > 0U) { /* drop the correction */
        c.q = 0U;
        info |= TVLQG_LQG_INFO_RESET | TVLQG_LQG_INFO_MISSED
                | (runtime ? 0U : TVLQG_LQG_INFO_DEGRADED);
        ok = TVLQG_FN(tvlqg_lqg_predict)(s, &c, c.xf, u, 0);
    }
    if (ok && runtime) { /* 6. the covariance */
        ok = TVLQG_FN(tvlqg_lqg_cov_predict)(s, &c, control_first ? s->P : c.Pf,
                                             control_first && c.q > 0U);
    }
    if (!ok) {
        TVLQG_FN(tvlqg_lqg_prior)(s, c.xn, c.Pn, TVLQG_FN(tvlqg_lqg_next_phase)(tab, t));
        info |= TVLQG_LQG_INFO_RESET;
    }
    TVLQG_FN(tvlqg_lqg_commit)(s, &c, u); /* 7. */
    *flags = info;
    return TVLQG_OK;
}

tvlqg_status TVLQG_FN(tvlqg_lqg_step)(TVLQG_LQG *s, const TVLQG_T *y, uint32_t valid,
                                      TVLQG_T *u_out, uint32_t *info)
{
    const TVLQG_LQG_TABLES *tab;
    tvlqg_status status;
    uint32_t flags = 0U;
    TVLQG_T *u;

    if (info != NULL) {
        *info = 0U;
    }
    if (s == NULL) {
        return TVLQG_ERR_NULL;
    }
    if (!TVLQG_FN(tvlqg_lqg_live)(s)) {
        return TVLQG_ERR_NOT_INITIALIZED; /* sizes unknown: u_out cannot be cleared */
    }
    if (!TVLQG_FN(tvlqg_lqg_sound)(s)) {
        return TVLQG_ERR_CORRUPT; /* nothing read from the instance can be trusted */
    }
    tab = s->tab;
    u = s->work + TVLQG_FN(tvlqg_lqg_u_at)(tab);
    status = TVLQG_FN(tvlqg_lqg_advance)(s, y, valid, u_out != NULL, 0, NULL, u, &flags);
    if (u_out != NULL) {
        uint32_t i;
        for (i = 0U; i < tab->m; ++i) {
            u_out[i] = u[i];
        }
    }
    if (info != NULL) {
        *info = flags;
    }
    return status;
}

tvlqg_status TVLQG_FN(tvlqg_lqg_track)(TVLQG_LQG *s, const TVLQG_T *y, uint32_t valid,
                                       const TVLQG_T *u_in, uint32_t *info)
{
    uint32_t flags = 0U;
    tvlqg_status status;

    if (info != NULL) {
        *info = 0U;
    }
    if (s == NULL) {
        return TVLQG_ERR_NULL;
    }
    if (!TVLQG_FN(tvlqg_lqg_live)(s)) {
        return TVLQG_ERR_NOT_INITIALIZED;
    }
    if (!TVLQG_FN(tvlqg_lqg_sound)(s)) {
        return TVLQG_ERR_CORRUPT;
    }
    status = TVLQG_FN(tvlqg_lqg_advance)(s, y, valid, 1, 1, u_in,
                                         s->work + TVLQG_FN(tvlqg_lqg_u_at)(s->tab), &flags);
    if (info != NULL) {
        *info = flags;
    }
    return status;
}

tvlqg_status TVLQG_FN(tvlqg_lqg_applied)(TVLQG_LQG *s, const TVLQG_T *u_in)
{
    const TVLQG_LQG_TABLES *tab;
    TVLQG_T *last;
    uint32_t i, m, n;

    if (s == NULL) {
        return TVLQG_ERR_NULL;
    }
    if (!TVLQG_FN(tvlqg_lqg_live)(s)) {
        return TVLQG_ERR_NOT_INITIALIZED;
    }
    if (!TVLQG_FN(tvlqg_lqg_sound)(s)) {
        return TVLQG_ERR_CORRUPT;
    }
    tab = s->tab;
    m = tab->m;
    n = tab->n;
    if (u_in == NULL) {
        return TVLQG_ERR_NULL;
    }
    if (!TVLQG_FN(tvlqg_lqg_vector_ok)(u_in, m, NULL)) {
        return TVLQG_ERR_NONFINITE_ARG; /* keep what was recorded (the step's output) */
    }
    last = s->work + TVLQG_FN(tvlqg_lqg_last_at)(tab);
    /* the last step predicted xhat_{k|k-1} with B_0 u_{k-1} (a delay 0 and plant data): correct
       it by B_0 (u_in - u_pushed) */
    if (s->k > 0U && tab->n_delays > 0U && tab->delays[0] == 0U
        && (s->k - 1U < tab->steps || tab->past_horizon != TVLQG_LQG_PAST_ERROR)) {
        const uint32_t t = TVLQG_LQG_IS_PERIODIC(tab)
                           ? ((s->phase == 0U) ? tab->steps - 1U : s->phase - 1U)
                           : ((s->k - 1U < tab->steps) ? s->k - 1U : tab->steps - 1U);
        const TVLQG_T *B0 = TVLQG_FN(tvlqg_lqg_at)(tab->B, tab->varying, TVLQG_LQG_TV_B, t,
                                                   (size_t)tab->n_delays * n * m);
        for (i = 0U; i < n; ++i) {
            TVLQG_T acc = (TVLQG_T)0;
            uint32_t b;
            for (b = 0U; b < m; ++b) {
                acc += B0[(size_t)i * m + b] * (u_in[b] - last[b]);
            }
            s->xhat[i] = s->xhat[i] + acc;
        }
    }
    for (i = 0U; i < m; ++i) {
        last[i] = u_in[i];
    }
    if (tab->d > 0U) {
        TVLQG_T *row = s->u_hist + (size_t)((s->head + tab->d - 1U) % tab->d) * m;
        for (i = 0U; i < m; ++i) {
            row[i] = u_in[i];
        }
    }
    return TVLQG_OK;
}

/* Switch the instance to other tables (a controller family's members): every quantity of the
   instance keeps its meaning, so nothing but the tables pointer (and the check word) changes. */
tvlqg_status TVLQG_FN(tvlqg_lqg_select)(TVLQG_LQG *s, const TVLQG_LQG_TABLES *tab)
{
    const TVLQG_LQG_TABLES *old;
    tvlqg_status status;
    uint32_t i;

    if (s == NULL) {
        return TVLQG_ERR_NULL;
    }
    if (!TVLQG_FN(tvlqg_lqg_live)(s)) {
        return TVLQG_ERR_NOT_INITIALIZED;
    }
    if (!TVLQG_FN(tvlqg_lqg_sound)(s)) {
        return TVLQG_ERR_CORRUPT;
    }
    if (tab == NULL) {
        return TVLQG_ERR_NULL;
    }
    status = TVLQG_FN(tvlqg_lqg_check)(tab);
    if (status != TVLQG_OK) {
        return status;
    }
    old = s->tab;
    /* the ring, xhat (P), k, the phase and the last applied input must read as they did */
    if (tab->n != old->n || tab->m != old->m || tab->d != old->d || tab->sensors != old->sensors
        || tab->rows != old->rows || tab->steps != old->steps || tab->mode != old->mode
        || tab->information != old->information || tab->past_horizon != old->past_horizon
        || tab->on_error != old->on_error) {
        return TVLQG_ERR_CONFIG;
    }
    for (i = 0U; i <= tab->sensors; ++i) {
        if (tab->sensor_row[i] != old->sensor_row[i]) {
            return TVLQG_ERR_CONFIG;
        }
    }
    s->tab = tab;
    s->seal = TVLQG_FN(tvlqg_lqg_seal)(s);
    return TVLQG_OK;
}

#undef TVLQG_IS_FINITE
