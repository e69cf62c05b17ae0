/*
 * fuzz_lqg_contract.inc: the contract driver of one generated sensors-runtime controller
 * (tvlqg_lqg), included by fuzz_contract.c once per controller after it defines
 *   FL_P(x)   the controller's lower-case names (prefix_##x)
 *   FL_N, FL_M, FL_D, FL_ROWS, FL_SENSORS, FL_STEPS   its size macros
 *   FL_T, FL_MAX   its scalar type and the type's largest finite value
 * The oracles are those of fuzz_contract.c, from docs/c_runtime_lqg.md.
 */

typedef struct {
    int state;
    int calm; /* initialised with the spec's x0 and u_past, fed normal readings since */
} FL_P(fl_model);

static int FL_P(fl_finite)(const FL_T *v, uint32_t count)
{
    uint32_t i;
    for (i = 0U; i < count; ++i) {
        if (!isfinite(v[i])) {
            return 0;
        }
    }
    return 1;
}

static FL_T FL_P(fl_scalar)(fz_reader *r, int special)
{
    FL_T v;
    if (special) {
        static const FL_T table[] = {
            (FL_T)0, -(FL_T)0, (FL_T)1, -(FL_T)1, (FL_T)1e-30f, (FL_T)-1e30f, (FL_T)3.4e37f,
            FL_MAX, -FL_MAX, (FL_T)1e10f, (FL_T)1000, (FL_T)-1e4f, (FL_T)FLT_MIN,
        };
        uint8_t c = (uint8_t)(fz_byte(r) % 16U);
        if (c == 13U) {
            return (FL_T)NAN;
        }
        if (c == 14U) {
            return (FL_T)INFINITY;
        }
        if (c == 15U) {
            return -(FL_T)INFINITY;
        }
        return table[c];
    }
    fz_bytes(r, &v, sizeof v);
    return v;
}

/* One step, checked; y may be NULL, u_out NULL when null_out. Returns the status; u_seen (if
   not NULL) receives u_out. */
static tvlqg_status FL_P(fl_step_u)(FL_P(lqg) *s, FL_P(fl_model) *md, const FL_T *y,
                                    uint32_t valid, int null_out, FL_T *u_seen)
{
    FL_P(lqg) before;
    FL_T u[FL_M];
    uint32_t k0 = FL_P(step_index)(s), next0 = FL_P(sensors_next)(s), i;
    tvlqg_status got;

    (void)memset(u, 0x5a, sizeof u);
    (void)memcpy(&before, s, sizeof before);
    got = FL_P(step)(s, y, valid, null_out ? NULL : u);
    if (u_seen != NULL) {
        (void)memcpy(u_seen, u, sizeof u);
    }
    FC_CHECK(ORACLE_STATUS, got == TVLQG_OK || got == TVLQG_ERR_NULL
                                || got == TVLQG_ERR_NOT_INITIALIZED
                                || got == TVLQG_ERR_NONFINITE_RESULT || got == TVLQG_ERR_PAST_HORIZON
                                || got == TVLQG_ERR_SINGULAR || got == TVLQG_ERR_MASK
                                || got == TVLQG_ERR_CORRUPT);
    if (!null_out) {
        FC_CHECK(ORACLE_U, FL_P(fl_finite)(u, FL_M));
        if (got != TVLQG_OK) { /* u = 0 on every error (p_step zeros it even when refused) */
            for (i = 0U; i < FL_M; ++i) {
                FC_CHECK(ORACLE_U, u[i] == (FL_T)0);
            }
        }
    }
    if (md->state != FC_LIVE) { /* refused: nothing changes but info, which is 0 */
        FC_CHECK(ORACLE_REFUSED, got == ((md->state == FC_NOINIT) ? TVLQG_ERR_NOT_INITIALIZED
                                                                  : TVLQG_ERR_CORRUPT));
        FC_CHECK(ORACLE_INFO, s->info == 0U);
        before.info = 0U;
        FC_CHECK(ORACLE_REFUSED, memcmp(&before, s, sizeof before) == 0);
        FC_CHECK(ORACLE_REFUSED, FL_P(sensors_next)(s) == 0U);
        /* step_index makes the entry checks: a refused instance reads 0 (docs/c_runtime_lqg.md;
           once it reported the corrupted instance's k, found by this target) */
        FC_CHECK(ORACLE_REFUSED, FL_P(step_index)(s) == 0U);
        return got;
    }
    FC_CHECK(ORACLE_K, FL_P(step_index)(s) == ((k0 == UINT32_MAX) ? k0 : k0 + 1U));
    if (got == TVLQG_OK) {
        FC_CHECK(ORACLE_INFO, (s->info & TVLQG_LQG_INFO_FALLBACK) == 0U);
    } else {
        FC_CHECK(ORACLE_INFO, (s->info & TVLQG_LQG_INFO_FALLBACK) != 0U);
    }
    if (k0 < FL_STEPS) {
        if ((valid >> FL_SENSORS) != 0U) {
            FC_CHECK(ORACLE_STATUS, got == TVLQG_ERR_MASK);
        } else if (null_out || (y == NULL && (valid & next0) != 0U)) {
            FC_CHECK(ORACLE_STATUS, got == TVLQG_ERR_NULL);
        }
    } else if ((valid >> FL_SENSORS) == 0U && !null_out && y != NULL) {
        FC_CHECK(ORACLE_STATUS, got == TVLQG_ERR_PAST_HORIZON);
    }
    return got;
}

static tvlqg_status FL_P(fl_step)(FL_P(lqg) *s, FL_P(fl_model) *md, const FL_T *y,
                                  uint32_t valid, int null_out)
{
    return FL_P(fl_step_u)(s, md, y, valid, null_out, NULL);
}

/* A normal step: y = 0.1 on every row (the plant at rest), the scheduled sensors valid. */
static tvlqg_status FL_P(fl_normal)(FL_P(lqg) *s, FL_P(fl_model) *md)
{
    FL_T y[FL_ROWS];
    uint32_t i, k0 = FL_P(step_index)(s);
    tvlqg_status got;
    for (i = 0U; i < FL_ROWS; ++i) {
        y[i] = (FL_T)0.1f;
    }
    got = FL_P(fl_step)(s, md, y, FL_P(sensors_next)(s), 0);
    if (md->state == FC_LIVE && md->calm && k0 < FL_STEPS) {
        FC_CHECK(ORACLE_NEXT, got == TVLQG_OK);
        FC_CHECK(ORACLE_NEXT, (s->info & (TVLQG_LQG_INFO_RESET | TVLQG_LQG_INFO_FALLBACK)) == 0U);
    }
    return got;
}

static void FL_P(fl_op)(FL_P(lqg) *s, FL_P(fl_model) *md, unsigned action, fz_reader *r)
{
    FL_T y[FL_ROWS], x0[FL_N], u_past[FL_D * FL_M];
    tvlqg_status got;
    uint32_t i, count, valid;
    uint8_t c;

    switch (action) {
    case 0U: /* init: the spec's x0 and u_past */
        FC_CHECK(ORACLE_STATUS, FL_P(init)(s) == TVLQG_OK);
        FC_CHECK(ORACLE_K, FL_P(step_index)(s) == 0U);
        md->state = FC_LIVE;
        md->calm = 1;
        break;
    case 1U: /* init_with: arbitrary x0 and u_past (NaN, Inf, beyond the bound), or NULL */
        c = fz_byte(r);
        for (i = 0U; i < FL_N; ++i) {
            x0[i] = FL_P(fl_scalar)(r, (int)(c & 4U));
        }
        for (i = 0U; i < FL_D * FL_M; ++i) {
            u_past[i] = FL_P(fl_scalar)(r, (int)(c & 4U));
        }
        got = FL_P(init_with)(s, ((c & 1U) != 0U) ? x0 : NULL, ((c & 2U) != 0U) ? u_past : NULL);
        FC_CHECK(ORACLE_STATUS, got == TVLQG_OK || got == TVLQG_ERR_NONFINITE_ARG
                                    || got == TVLQG_ERR_RANGE);
        if (((c & 1U) != 0U && !FL_P(fl_finite)(x0, FL_N))
            || ((c & 2U) != 0U && !FL_P(fl_finite)(u_past, FL_D * FL_M))) {
            FC_CHECK(ORACLE_STATUS, got != TVLQG_OK);
        }
        md->state = (got == TVLQG_OK) ? FC_LIVE : FC_NOINIT;
        md->calm = (got == TVLQG_OK && (c & 3U) == 0U);
        if (got == TVLQG_OK) {
            FC_CHECK(ORACLE_K, FL_P(step_index)(s) == 0U);
        }
        break;
    case 2U: /* a step with raw bit patterns and a mask (sometimes with bits beyond the sensors) */
    case 3U: /* a step with special values */
        c = fz_byte(r);
        for (i = 0U; i < FL_ROWS; ++i) {
            y[i] = FL_P(fl_scalar)(r, action == 3U);
        }
        valid = ((c & 0x80U) != 0U) ? (uint32_t)c : (uint32_t)c & ((1U << FL_SENSORS) - 1U);
        (void)FL_P(fl_step)(s, md, y, valid, 0);
        md->calm = 0;
        break;
    case 4U: /* NULL pointers: the fallback on a usable instance */
        c = fz_byte(r);
        for (i = 0U; i < FL_ROWS; ++i) {
            y[i] = (FL_T)0.1f;
        }
        FC_CHECK(ORACLE_STATUS, FL_P(step)(NULL, y, 1U, y) == TVLQG_ERR_NULL);
        FC_CHECK(ORACLE_STATUS, FL_P(init)(NULL) == TVLQG_ERR_NULL);
        FC_CHECK(ORACLE_K, FL_P(step_index)(NULL) == 0U);
        (void)FL_P(fl_step)(s, md, NULL, (uint32_t)c & ((1U << FL_SENSORS) - 1U), 0);
        (void)FL_P(fl_step)(s, md, y, FL_P(sensors_next)(s), 1);
        break;
    case 5U: /* a burst of normal steps (past the horizon too) */
        count = (uint32_t)(fz_byte(r) % 32U);
        for (i = 0U; i < count; ++i) {
            (void)FL_P(fl_normal)(s, md);
        }
        break;
    case 6U: /* (c >> 1) % 8 normal steps, one wild reading on the scheduled sensors, a normal one */
        c = fz_byte(r);
        for (i = 0U; i < FL_ROWS; ++i) {
            y[i] = FL_P(fl_scalar)(r, (int)(c & 1U));
        }
        for (count = ((uint32_t)c >> 1) % 8U; count > 0U; --count) {
            (void)FL_P(fl_normal)(s, md);
        }
        if (md->state == FC_LIVE && md->calm && FL_P(step_index)(s) + 1U < FL_STEPS) {
            /* the step without readings, on the same instance, then its bytes restored (same
               address: the check word still holds) */
            FL_P(lqg) saved;
            FL_T u_none[FL_M], u_wild[FL_M];
            (void)memcpy(&saved, s, sizeof saved);
            FC_CHECK(ORACLE_NEXT, FL_P(step)(s, NULL, 0U, u_none) == TVLQG_OK);
            (void)memcpy(s, &saved, sizeof saved);
            got = FL_P(fl_step_u)(s, md, y, FL_P(sensors_next)(s), 0, u_wild);
            FC_CHECK(ORACLE_NEXT, got == TVLQG_OK);
            if ((s->info & TVLQG_LQG_INFO_RESET) != 0U) { /* the correction dropped: as if no
                                                              reading had been used */
                FC_CHECK(ORACLE_NEXT, memcmp(u_wild, u_none, sizeof u_wild) == 0);
            }
            (void)FL_P(fl_normal)(s, md);
            md->calm = 0; /* the claim is about one wild reading in a normal loop */
        } else {
            (void)FL_P(fl_step)(s, md, y, FL_P(sensors_next)(s), 0);
            md->calm = 0;
        }
        break;
    default: /* memory corruption: ring head out of range; or forget (zeroed, 0xA5) */
        c = fz_byte(r);
        if ((c & 1U) == 0U) {
            if (md->state == FC_LIVE) {
                s->core.head = (c >= 0xF0U) ? UINT32_MAX : FL_D + ((uint32_t)c >> 1) % 4U;
                md->state = FC_CORRUPT;
            }
        } else {
            (void)memset(s, ((c & 2U) != 0U) ? 0xA5 : 0, sizeof *s);
            md->state = FC_NOINIT;
        }
        md->calm = 0;
        break;
    }
}
