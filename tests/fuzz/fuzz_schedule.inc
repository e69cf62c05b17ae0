/*
 * fuzz_schedule.inc: the fuzz driver for one generated schedule (runtime_c/tvlqg_sched.h),
 * included by fuzz_runtime.c after it defines
 *   FS_P(x)      the schedule's lower-case names (prefix_##x)
 *   FS_N, FS_M, FS_P_ROWS, FS_SENSORS, FS_STEPS, FS_LEAN (1 in lean mode)   sizes and mode
 *   FS_T         the scalar type; FS_IS_ON the runtime's tvlqg_sched_is_on_f32/_f64
 *
 * No reference model here (the bit-level reference is the Python golden model of tvlqg verify);
 * the checks are the documented contract of tvlqg_sched.h, predicted from the arguments alone:
 * TVLQG_ERR_NOT_INITIALIZED before a successful init, TVLQG_ERR_PAST_HORIZON at t >= steps,
 * TVLQG_ERR_MASK for bits of sensors that do not exist, TVLQG_ERR_NULL for a NULL y with a used
 * reading, TVLQG_ERR_NONFINITE_ARG exactly when a used reading is NaN or infinite, else OK or a
 * numerical error (singular, overflow); on success finite outputs equal to the instance's, t
 * advanced by one and the info word (MISSED iff a scheduled reading did not arrive, DEGRADED iff
 * also lean); on any error zero outputs, info 0 and the instance unchanged (the scratch `work`
 * and `rows` may change).
 */

static int FS_P(fs_finite)(const FS_T *v, uint32_t count)
{
    uint32_t i;
    for (i = 0U; i < count; ++i) {
        if (!isfinite(v[i])) {
            return 0;
        }
    }
    return 1;
}

/* The status the contract predicts for a step, or -1 for "OK or a numerical error". */
static int FS_P(fs_expect)(const FS_P(sched) *s, int initialised, const FS_T *y, uint32_t mask,
                           uint32_t *on_out)
{
    const FS_P(tables_t) *tab = &FS_P(tables);
    uint32_t j, r, on = 0U;
    *on_out = 0U;
    if (!initialised) {
        return TVLQG_ERR_NOT_INITIALIZED;
    }
    if (s->core.t >= FS_STEPS) {
        return TVLQG_ERR_PAST_HORIZON;
    }
    if (FS_SENSORS < 32U && (mask >> FS_SENSORS) != 0U) {
        return TVLQG_ERR_MASK;
    }
    for (j = 0U; j < FS_SENSORS; ++j) {
        if (FS_IS_ON(tab, s->core.t, j)) {
            on |= 1U << j;
        }
    }
    *on_out = on;
    if ((on & mask) != 0U && y == NULL) {
        return TVLQG_ERR_NULL;
    }
    if (FS_LEAN && (on & ~mask) != 0U) {
        return -1; /* lean with a missed reading: no reading is used */
    }
    for (r = 0U; r < FS_P_ROWS; ++r) {
        if (((on & mask) >> tab->row_sensor[r]) & 1U) {
            if (!isfinite(y[r])) {
                return TVLQG_ERR_NONFINITE_ARG;
            }
        }
    }
    return -1;
}

static void FS_P(fs_step)(FS_P(sched) *s, int *initialised, const FS_T *y, uint32_t mask)
{
    unsigned char before[offsetof(FS_P(sched), work)];
    FS_T x[FS_N], u[FS_M];
    uint32_t info = 77U, on, i, t0 = s->core.t;
    tvlqg_status got;
    int want;

    for (i = 0U; i < FS_N; ++i) {
        x[i] = (FS_T)12345;
    }
    for (i = 0U; i < FS_M; ++i) {
        u[i] = (FS_T)12345;
    }
    (void)memcpy(before, s, sizeof before);
    want = FS_P(fs_expect)(s, *initialised, y, mask, &on);
    got = FS_P(step)(s, y, mask, x, u, &info);
    if (want >= 0) {
        FZ_CHECK(got == (tvlqg_status)want);
    } else {
        FZ_CHECK(got == TVLQG_OK || got == TVLQG_ERR_SINGULAR || got == TVLQG_ERR_NONFINITE_RESULT);
    }
    if (got == TVLQG_OK) {
        const uint32_t missed = ((on & ~mask) != 0U) ? TVLQG_SCHED_INFO_MISSED : 0U;
        FZ_CHECK(info == ((missed != 0U && FS_LEAN) ? (missed | TVLQG_SCHED_INFO_DEGRADED) : missed));
        FZ_CHECK(s->core.t == t0 + 1U);
        FZ_CHECK(FS_P(fs_finite)(x, FS_N) && FS_P(fs_finite)(u, FS_M));
        FZ_CHECK(memcmp(x, s->xhat, sizeof x) == 0 && memcmp(u, s->u1, sizeof u) == 0);
#if !FS_LEAN
        FZ_CHECK(FS_P(fs_finite)(s->Q, FS_N * FS_N));
        for (i = 0U; i < FS_N * FS_N; ++i) {
            FZ_CHECK(memcmp(&s->Q[i], &s->Q[(i % FS_N) * FS_N + i / FS_N], sizeof(FS_T)) == 0);
        }
#endif
        return;
    }
    FZ_CHECK(info == 0U);
    FZ_CHECK(memcmp(before, s, sizeof before) == 0);
    if (got != TVLQG_ERR_NOT_INITIALIZED && got != TVLQG_ERR_NULL) {
        for (i = 0U; i < FS_N; ++i) {
            FZ_CHECK(x[i] == (FS_T)0);
        }
        for (i = 0U; i < FS_M; ++i) {
            FZ_CHECK(u[i] == (FS_T)0);
        }
    }
}

static FS_T FS_P(fs_scalar)(fz_reader *r, int special)
{
    FS_T v;
    if (special) {
        static const double table[] = {0.0, -0.0, 1.0, -1.0, 1e-30, 1e30, -1e30, 1e300,
                                       4.9406564584124654e-324, 3.4028234663852886e38};
        uint8_t c = fz_byte(r);
        if (c % 13U == 10U) {
            return (FS_T)NAN;
        }
        if (c % 13U == 11U) {
            return (FS_T)INFINITY;
        }
        if (c % 13U == 12U) {
            return -(FS_T)INFINITY;
        }
        return (FS_T)table[c % 13U];
    }
    fz_bytes(r, &v, sizeof v);
    return v;
}

/* One operation: init, a step with raw or special readings and a fuzzed mask, a step with
 * y = NULL, NULL instances, a burst of steps (past the horizon), or forgetting the instance. */
static void FS_P(fs_op)(FS_P(sched) *s, int *initialised, unsigned action, fz_reader *r)
{
    FS_T y[FS_P_ROWS], u[FS_M];
    uint32_t i, count, mask;

    switch (action) {
    case 0U:
        FZ_CHECK(FS_P(init)(s, u) == TVLQG_OK);
        FZ_CHECK(FS_P(fs_finite)(u, FS_M) && s->core.t == 0U);
        *initialised = 1;
        break;
    case 1U:
    case 2U:
        mask = fz_byte(r);
        for (i = 0U; i < FS_P_ROWS; ++i) {
            y[i] = FS_P(fs_scalar)(r, action == 2U);
        }
        FS_P(fs_step)(s, initialised, y, mask);
        break;
    case 3U:
        FS_P(fs_step)(s, initialised, NULL, fz_byte(r));
        break;
    case 4U:
        FZ_CHECK(FS_P(step)(NULL, y, 0U, y, u, &i) == TVLQG_ERR_NULL && i == 0U);
        FZ_CHECK(FS_P(init)(NULL, u) == TVLQG_ERR_NULL);
        break;
    case 5U:
        count = (uint32_t)fz_byte(r) % 16U;
        mask = fz_byte(r);
        for (i = 0U; i < FS_P_ROWS; ++i) {
            y[i] = FS_P(fs_scalar)(r, 1);
        }
        for (i = 0U; i < count; ++i) {
            FS_P(fs_step)(s, initialised, (i % 3U == 2U) ? NULL : y, mask >> (i % 4U));
        }
        break;
    default:
        (void)memset(s, 0, sizeof *s);
        *initialised = 0;
        break;
    }
}
