/* The failure classes of test_status_family.c for one scalar build (T, SFX, BIG defined). */

static const T SFX(one)[1] = {1.0};
static const T SFX(zero)[1] = {0.0};
static const T SFX(half)[2] = {0.5, 0.5};
static const T SFX(big)[2] = {BIG, BIG};

static SFX(tvlqg_gains) SFX(gains)(const T *Kx)
{
    SFX(tvlqg_gains) g;
    memset(&g, 0, sizeof g);
    g.n = 1U;
    g.m = 1U;
    g.d = 0U;
    g.steps = 2U;
    g.past_horizon = TVLQG_PAST_ERROR;
    g.Kx = Kx;
    g.k_off = SFX(half);
    return g;
}

static failure_codes SFX(ctrl_codes)(void)
{
    failure_codes c;
    SFX(tvlqg_ctrl) ctrl, fresh;
    SFX(tvlqg_gains) g = SFX(gains)(SFX(half)), bad = SFX(gains)(SFX(half)),
                     huge = SFX(gains)(SFX(big));
    T x[1] = {1.0}, u[1];
    memset(&fresh, 0, sizeof fresh);
    bad.n = 0U;
    c.null_instance = SFX(tvlqg_ctrl_step)(NULL, x, u);
    c.not_initialized = SFX(tvlqg_ctrl_step)(&fresh, x, u);
    c.config = SFX(tvlqg_ctrl_init)(&ctrl, &bad, NULL, NULL);
    assert_int_equal(SFX(tvlqg_ctrl_init)(&ctrl, &g, NULL, NULL), TVLQG_OK);
    x[0] = (T)NAN;
    u[0] = 5.0;
    c.nonfinite_arg = SFX(tvlqg_ctrl_step)(&ctrl, x, u);
    assert_true(u[0] == (T)0);
    x[0] = 1.0; /* the failed step took step 0 (the controller's time never slips) */
    assert_int_equal(SFX(tvlqg_ctrl_step)(&ctrl, x, u), TVLQG_OK);
    u[0] = 5.0;
    c.past_horizon = SFX(tvlqg_ctrl_step)(&ctrl, x, u);
    assert_true(u[0] == (T)0);
    assert_int_equal(SFX(tvlqg_ctrl_init)(&ctrl, &huge, NULL, NULL), TVLQG_OK);
    x[0] = (T)BIG;
    c.nonfinite_result = SFX(tvlqg_ctrl_step)(&ctrl, x, u);
    return c;
}

/* The sensors runtime: n = m = q = 1, one sensor read at both steps, precomputed gains. */
static const uint8_t SFX(on)[2] = {1U, 1U};
static const uint16_t SFX(rows)[2] = {0U, 1U};
static const uint32_t SFX(no_delay)[1] = {0U};
static const uint32_t SFX(K_off)[3] = {0U, 1U, 2U};

static SFX(tvlqg_lqg_tables) SFX(lqg_tables)(const T *Kx)
{
    SFX(tvlqg_lqg_tables) t;
    memset(&t, 0, sizeof t);
    t.n = 1U;
    t.m = 1U;
    t.d = 0U;
    t.sensors = 1U;
    t.rows = 1U;
    t.steps = 2U;
    t.mode = TVLQG_LQG_PRECOMPUTED;
    t.information = TVLQG_LQG_MEASURE_FIRST;
    t.past_horizon = TVLQG_LQG_PAST_ERROR;
    t.n_delays = 1U;
    t.sched = SFX(on);
    t.sensor_row = SFX(rows);
    t.delays = SFX(no_delay);
    t.Kx = Kx;
    t.A = SFX(half);
    t.B = SFX(one);
    t.C = SFX(one);
    t.x0 = SFX(zero);
    t.K_off = SFX(K_off);
    t.K = SFX(half);
    return t;
}

typedef struct {
    SFX(tvlqg_lqg) core;
    T xhat[1], work[TVLQG_LQG_WORK_PRECOMPUTED(1U, 1U, 1U)];
    uint32_t idx[TVLQG_LQG_INDEX(1U)];
} SFX(lqg_inst);

static failure_codes SFX(lqg_codes)(void)
{
    failure_codes c;
    SFX(lqg_inst) s, fresh;
    SFX(tvlqg_lqg_tables) t = SFX(lqg_tables)(SFX(half)), bad = SFX(lqg_tables)(SFX(half)),
                          huge = SFX(lqg_tables)(SFX(big));
    T y[1] = {1.0}, u[1];
    uint32_t info;
    memset(&fresh, 0, sizeof fresh);
    bad.n = 0U;
    c.null_instance = SFX(tvlqg_lqg_step)(NULL, y, 1U, u, &info);
    c.not_initialized = SFX(tvlqg_lqg_step)(&fresh.core, y, 1U, u, &info);
    c.config = SFX(tvlqg_lqg_init)(&s.core, &bad, NULL, s.xhat, NULL, s.work, s.idx);
    assert_int_equal(SFX(tvlqg_lqg_init)(&s.core, &t, NULL, s.xhat, NULL, s.work, s.idx), TVLQG_OK);
    assert_int_equal(SFX(tvlqg_lqg_step)(&s.core, y, 1U, u, &info), TVLQG_OK);
    u[0] = (T)NAN; /* the actuator reports a NaN input: refused, the step's output kept */
    c.nonfinite_arg = SFX(tvlqg_lqg_applied)(&s.core, u);
    assert_int_equal(SFX(tvlqg_lqg_step)(&s.core, y, 1U, u, &info), TVLQG_OK);
    u[0] = 5.0;
    c.past_horizon = SFX(tvlqg_lqg_step)(&s.core, y, 1U, u, &info);
    assert_true(u[0] == (T)0);
    assert_int_equal(SFX(tvlqg_lqg_init)(&s.core, &huge, NULL, s.xhat, NULL, s.work, s.idx), TVLQG_OK);
    y[0] = (T)BIG;
    c.nonfinite_result = SFX(tvlqg_lqg_step)(&s.core, y, 1U, u, &info);
    assert_true(u[0] == (T)0); /* the fallback input */
    return c;
}
