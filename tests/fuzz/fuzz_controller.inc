/*
 * fuzz_controller.inc: the fuzz driver for one generated controller, included by fuzz_runtime.c
 * once per controller after it defines
 *   FZ_P(x)   the controller's lower-case names (prefix_##x)
 *   FZ_N, FZ_M, FZ_D, FZ_STEPS   its size macros
 *   FZ_T      its scalar type
 * and FZ_GAINS, the runtime's gains type.
 *
 * An independent reference of the law (seed 000, eq. 27) and of the contract of docs/c_runtime.md
 * (API 3) is kept next to the instance: inputs in a plain array shifted by one per step (no
 * ring), finiteness from <math.h>, the clamp and the fallback (zero or hold, per the descriptor's
 * on_error) recomputed here. Every call's status and output bits are checked against it, and
 * every step of an initialised instance must record its output and advance k; a call on an
 * instance that is not initialised must change nothing and leave u_out alone. Any difference
 * aborts (a libFuzzer crash).
 */

typedef struct {
    int initialised;
    uint32_t k;
    FZ_T hist[(FZ_D > 0U) ? FZ_D : 1U][FZ_M]; /* hist[j] = u_{k-d+j}, oldest first */
    FZ_T last[FZ_M];                           /* the last recorded input (the hold fallback's) */
} FZ_P(fz_model);

static int FZ_P(fz_all_finite)(const FZ_T *v, uint32_t count)
{
    uint32_t i;
    for (i = 0U; i < count; ++i) {
        if (!isfinite(v[i])) {
            return 0;
        }
    }
    return 1;
}

static FZ_T FZ_P(fz_clamp)(uint32_t i, FZ_T v)
{
    const FZ_GAINS *g = &FZ_P(gains);
    if (g->u_min != NULL && v < g->u_min[i]) {
        v = g->u_min[i];
    }
    if (g->u_max != NULL && v > g->u_max[i]) {
        v = g->u_max[i];
    }
    return v;
}

static FZ_T FZ_P(fz_fallback)(const FZ_P(fz_model) *md, uint32_t i)
{
    FZ_T v = (FZ_T)0;
    if (FZ_P(gains).on_error == TVLQG_ON_ERROR_HOLD && isfinite(md->last[i])) {
        v = md->last[i];
    }
    return FZ_P(fz_clamp)(i, v);
}

/* The status init_with must return for u_past (entry by entry: finite, then within limits). */
static tvlqg_status FZ_P(fz_init_status)(const FZ_T *u_past)
{
    uint32_t i;
    for (i = 0U; i < FZ_D * FZ_M; ++i) {
        if (!isfinite(u_past[i])) {
            return TVLQG_ERR_NONFINITE_ARG;
        }
        if (FZ_P(fz_clamp)(i % FZ_M, u_past[i]) != u_past[i]) {
            return TVLQG_ERR_LIMITS;
        }
    }
    return TVLQG_OK;
}

static void FZ_P(fz_model_init)(FZ_P(fz_model) *md, const FZ_T *u_past)
{
    uint32_t j, b;
    md->initialised = 1;
    md->k = 0U;
    for (j = 0U; j < FZ_D; ++j) {
        for (b = 0U; b < FZ_M; ++b) {
            md->hist[j][b] = u_past[j * FZ_M + b];
        }
    }
    for (b = 0U; b < FZ_M; ++b) {
        md->last[b] = (FZ_D > 0U) ? md->hist[FZ_D - 1U][b] : FZ_P(fz_clamp)(b, (FZ_T)0);
    }
}

/* Expected status and u (the law's u clamped; the caller substitutes the fallback on error). */
static tvlqg_status FZ_P(fz_expect)(const FZ_P(fz_model) *md, const FZ_T *x, FZ_T *u)
{
    const FZ_GAINS *g = &FZ_P(gains);
    const FZ_T *Kx, *Ku, *ko;
    uint32_t i, j, b;
    if (!md->initialised) {
        return TVLQG_ERR_NOT_INITIALIZED;
    }
    if (x == NULL) {
        return TVLQG_ERR_NULL;
    }
    if (!FZ_P(fz_all_finite)(x, FZ_N)) {
        return TVLQG_ERR_NONFINITE_ARG;
    }
    if (md->k < FZ_STEPS) {
        Kx = g->Kx + (size_t)md->k * FZ_M * FZ_N;
        Ku = (FZ_D > 0U) ? g->Ku + (size_t)md->k * FZ_D * FZ_M * FZ_M : NULL;
        ko = g->k_off + (size_t)md->k * FZ_M;
    } else if (g->past_horizon == TVLQG_PAST_HOLD) {
        Kx = g->Kx + (size_t)(FZ_STEPS - 1U) * FZ_M * FZ_N;
        Ku = (FZ_D > 0U) ? g->Ku + (size_t)(FZ_STEPS - 1U) * FZ_D * FZ_M * FZ_M : NULL;
        ko = g->k_off + (size_t)(FZ_STEPS - 1U) * FZ_M;
    } else if (g->past_horizon == TVLQG_PAST_STATIONARY) {
        Kx = g->Kx_inf;
        Ku = g->Ku_inf;
        ko = g->k_off_inf;
    } else {
        return TVLQG_ERR_PAST_HORIZON;
    }
    for (i = 0U; i < FZ_M; ++i) {
        FZ_T acc = (FZ_T)0;
        for (j = 0U; j < FZ_N; ++j) {
            acc = acc + Kx[i * FZ_N + j] * x[j];
        }
        for (j = 0U; j < FZ_D; ++j) {
            for (b = 0U; b < FZ_M; ++b) {
                acc = acc + Ku[(j * FZ_M + i) * FZ_M + b] * md->hist[j][b];
            }
        }
        acc = acc + ko[i];
        u[i] = -acc;
    }
    if (!FZ_P(fz_all_finite)(u, FZ_M)) {
        return TVLQG_ERR_NONFINITE_RESULT;
    }
    for (i = 0U; i < FZ_M; ++i) {
        u[i] = FZ_P(fz_clamp)(i, u[i]);
    }
    return TVLQG_OK;
}

/* u becomes the input of step k; k advances (saturating). */
static void FZ_P(fz_model_push)(FZ_P(fz_model) *md, const FZ_T *u)
{
    uint32_t j, b;
    for (j = 0U; j + 1U < FZ_D; ++j) {
        for (b = 0U; b < FZ_M; ++b) {
            md->hist[j][b] = md->hist[j + 1U][b];
        }
    }
    for (b = 0U; b < FZ_M; ++b) {
        if (FZ_D > 0U) {
            md->hist[FZ_D - 1U][b] = u[b];
        }
        md->last[b] = u[b];
    }
    if (md->k != UINT32_MAX) {
        md->k += 1U;
    }
}

/* One step through the generated API, checked against the model. x or u_out may be NULL. */
static void FZ_P(fz_step)(FZ_P(ctrl) *ctrl, FZ_P(fz_model) *md, const FZ_T *x, int null_out)
{
    FZ_P(ctrl) before;
    FZ_T u[FZ_M], u_ref[FZ_M], sentinel;
    tvlqg_status got, want;
    uint32_t i;

    (void)memset(&sentinel, 0x5a, sizeof sentinel);
    for (i = 0U; i < FZ_M; ++i) {
        u[i] = sentinel;
    }
    (void)memcpy(&before, ctrl, sizeof before);
    want = FZ_P(fz_expect)(md, x, u_ref);
    if (null_out && md->initialised) {
        want = TVLQG_ERR_NULL;
    }
    got = FZ_P(step)(ctrl, x, null_out ? NULL : u);
    FZ_CHECK(got == want);
    if (!md->initialised) { /* refused: nothing changes, u_out untouched */
        FZ_CHECK(memcmp(&before, ctrl, sizeof before) == 0);
        FZ_CHECK(memcmp(u, &sentinel, sizeof sentinel) == 0);
        return;
    }
    if (got != TVLQG_OK) {
        for (i = 0U; i < FZ_M; ++i) {
            u_ref[i] = FZ_P(fz_fallback)(md, i);
        }
    }
    if (!null_out) {
        FZ_CHECK(memcmp(u, u_ref, sizeof u) == 0);
        FZ_CHECK(FZ_P(fz_all_finite)(u, FZ_M));
    }
    FZ_P(fz_model_push)(md, u_ref); /* time never slips: every step records its output */
    FZ_CHECK(ctrl->core.k == md->k);
}

/* applied(u): the input last recorded is replaced if u is finite. */
static void FZ_P(fz_applied)(FZ_P(ctrl) *ctrl, FZ_P(fz_model) *md, const FZ_T *u)
{
    tvlqg_status got = FZ_P(applied)(ctrl, u);
    uint32_t b;
    if (!md->initialised) {
        FZ_CHECK(got == TVLQG_ERR_NOT_INITIALIZED);
        return;
    }
    if (!FZ_P(fz_all_finite)(u, FZ_M)) {
        FZ_CHECK(got == TVLQG_ERR_NONFINITE_ARG);
        return;
    }
    FZ_CHECK(got == TVLQG_OK);
    for (b = 0U; b < FZ_M; ++b) {
        if (FZ_D > 0U) {
            md->hist[FZ_D - 1U][b] = u[b];
        }
        md->last[b] = u[b];
    }
}

/* Scalars from the input: raw bit patterns, or picks from the special values. */
static FZ_T FZ_P(fz_scalar)(fz_reader *r, int special)
{
    FZ_T v;
    if (special) {
        static const double table[] = {
            0.0, -0.0, 1.0, -1.0, 1e-30, -1e30, 3.4028234663852886e38, -3.4028234663852886e38,
            1e300, -1e300, 4.9406564584124654e-324, 1.1754943508222875e-38, 1e10, -1e-10,
        };
        uint8_t c = fz_byte(r);
        if (c % 17U == 14U) {
            return (FZ_T)NAN;
        }
        if (c % 17U == 15U) {
            return (FZ_T)INFINITY;
        }
        if (c % 17U == 16U) {
            return -(FZ_T)INFINITY;
        }
        return (FZ_T)table[c % 17U];
    }
    fz_bytes(r, &v, sizeof v);
    return v;
}

static void FZ_P(fz_read_x)(fz_reader *r, FZ_T *x, int special)
{
    uint32_t j;
    for (j = 0U; j < FZ_N; ++j) {
        x[j] = FZ_P(fz_scalar)(r, special);
    }
}

/* One operation chosen by `action` (see fuzz_runtime.c). */
static void FZ_P(fz_op)(FZ_P(ctrl) *ctrl, FZ_P(fz_model) *md, unsigned action, fz_reader *r)
{
    FZ_T x[FZ_N];
    FZ_T u_past[((FZ_D > 0U) ? FZ_D : 1U) * FZ_M];
    uint32_t i, count;

    switch (action) {
    case 0U: /* init with the spec's u_past */
        FZ_CHECK(FZ_P(init)(ctrl) == TVLQG_OK);
        FZ_P(fz_model_init)(md, FZ_P(gains).u_past);
        break;
    case 1U: /* init with arbitrary u_past (NaN and Inf included) */
        for (i = 0U; i < (uint32_t)(sizeof u_past / sizeof u_past[0]); ++i) {
            u_past[i] = FZ_P(fz_scalar)(r, (int)(i & 1U));
        }
        if (FZ_P(init_with)(ctrl, (FZ_D > 0U) ? u_past : NULL) == TVLQG_OK) {
            FZ_CHECK(FZ_P(fz_init_status)(u_past) == TVLQG_OK);
            FZ_P(fz_model_init)(md, u_past);
        } else { /* refused (NaN, Inf or outside the limits): not initialised */
            FZ_CHECK(FZ_P(fz_init_status)(u_past) != TVLQG_OK);
            md->initialised = 0;
        }
        break;
    case 2U: /* a step with raw bit patterns */
    case 3U: /* a step with special values */
        FZ_P(fz_read_x)(r, x, action == 3U);
        FZ_P(fz_step)(ctrl, md, x, 0);
        if (action == 3U) { /* the actuator applied something else (special values too) */
            FZ_T ua[FZ_M];
            for (i = 0U; i < FZ_M; ++i) {
                ua[i] = FZ_P(fz_scalar)(r, 1);
            }
            FZ_P(fz_applied)(ctrl, md, ua);
        }
        break;
    case 4U: /* NULL pointers */
        FZ_P(fz_read_x)(r, x, 1);
        FZ_CHECK(FZ_P(step)(NULL, x, x) == TVLQG_ERR_NULL);
        FZ_CHECK(FZ_P(init)(NULL) == TVLQG_ERR_NULL);
        FZ_P(fz_step)(ctrl, md, NULL, 0);
        FZ_P(fz_step)(ctrl, md, x, 1);
        if (md->initialised) { /* track without an input: the fallback is recorded */
            FZ_T fb[FZ_M];
            for (i = 0U; i < FZ_M; ++i) {
                fb[i] = FZ_P(fz_fallback)(md, i);
            }
            FZ_CHECK(FZ_P(track)(ctrl, x, NULL) == TVLQG_ERR_NULL);
            FZ_P(fz_model_push)(md, fb);
            FZ_CHECK(ctrl->core.k == md->k);
        } else {
            FZ_CHECK(FZ_P(track)(ctrl, x, x) == TVLQG_ERR_NOT_INITIALIZED);
        }
        break;
    case 5U: /* a burst of steps on one state: runs past the horizon */
        count = 4U * (uint32_t)fz_byte(r);
        FZ_P(fz_read_x)(r, x, 1);
        for (i = 0U; i < count; ++i) {
            FZ_P(fz_step)(ctrl, md, x, 0);
        }
        break;
    case 6U: /* move k (a caller-owned field), e.g. next to the UINT32_MAX saturation */
        fz_bytes(r, &count, sizeof count);
        if (md->initialised) {
            ctrl->core.k = count;
            md->k = count;
        }
        break;
    default: /* forget the instance: every step must now report NOT_INITIALIZED */
        (void)memset(ctrl, 0, sizeof *ctrl);
        md->initialised = 0;
        break;
    }
}
