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

static SFX(tvlqg_est_tables) SFX(est_tables)(void)
{
    static const uint32_t delays[1] = {0U};
    SFX(tvlqg_est_tables) t;
    memset(&t, 0, sizeof t);
    t.n = t.q = t.m = 1U;
    t.d = 0U;
    t.steps = 2U;
    t.mode = TVLQG_EST_RUNTIME;
    t.n_delays = 1U;
    t.delays = delays;
    t.C = t.D = t.H = t.x0 = t.x0_cov = t.e_cov = t.w_cov = SFX(one);
    t.w_mean = t.Cbar = t.Dbar = t.phi2 = t.rho = t.Hbar = t.g_var = SFX(zero);
    return t;
}

static failure_codes SFX(est_codes)(void)
{
    failure_codes c;
    SFX(tvlqg_ctrl) ctrl;
    SFX(tvlqg_est) est, fresh;
    SFX(tvlqg_gains) g = SFX(gains)(SFX(half));
    SFX(tvlqg_est_tables) t = SFX(est_tables)(), bad = SFX(est_tables)();
    T xhat[1], Sigma[1], work[TVLQG_EST_WORK_RUNTIME(1U, 1U, 1U)], z[1] = {1.0}, u[1];
    memset(&fresh, 0, sizeof fresh);
    bad.mode = 7U;
    assert_int_equal(SFX(tvlqg_ctrl_init)(&ctrl, &g, NULL, NULL), TVLQG_OK);
    c.null_instance = SFX(tvlqg_est_step)(NULL, z, u);
    c.not_initialized = SFX(tvlqg_est_step)(&fresh, z, u);
    c.config = SFX(tvlqg_est_init)(&est, &bad, &ctrl, xhat, Sigma, work);
    assert_int_equal(SFX(tvlqg_est_init)(&est, &t, &ctrl, xhat, Sigma, work), TVLQG_OK);
    z[0] = (T)INFINITY;
    u[0] = 5.0;
    c.nonfinite_arg = SFX(tvlqg_est_step)(&est, z, u);
    assert_true(u[0] == (T)0);
    z[0] = 1.0;
    assert_int_equal(SFX(tvlqg_est_step)(&est, z, u), TVLQG_OK);
    assert_int_equal(SFX(tvlqg_est_step)(&est, z, u), TVLQG_OK);
    u[0] = 5.0;
    c.past_horizon = SFX(tvlqg_est_step)(&est, z, u);
    assert_true(u[0] == (T)0);
    t.C = SFX(big); /* a missing sample: xhat' = C xhat = BIG * BIG overflows */
    assert_int_equal(SFX(tvlqg_ctrl_init)(&ctrl, &g, NULL, NULL), TVLQG_OK);
    assert_int_equal(SFX(tvlqg_est_init)(&est, &t, &ctrl, xhat, Sigma, work), TVLQG_OK);
    xhat[0] = (T)BIG;
    c.nonfinite_result = SFX(tvlqg_est_step)(&est, NULL, u);
    return c;
}

static SFX(tvlqg_sched_tables) SFX(sched_tables)(const T *A)
{
    static const uint8_t on[2] = {1U, 1U};
    static const uint8_t row_sensor[1] = {0U};
    SFX(tvlqg_sched_tables) t;
    memset(&t, 0, sizeof t);
    t.n = t.m = t.p = t.sensors = 1U;
    t.steps = 2U;
    t.mode = TVLQG_SCHED_PRECOMPUTED;
    t.A = A;
    t.B = t.C = t.m0 = SFX(one);
    t.Kc = t.Kf = SFX(half);
    t.sched = on;
    t.row_sensor = row_sensor;
    return t;
}

static failure_codes SFX(sched_codes)(void)
{
    failure_codes c;
    SFX(tvlqg_sched) s, fresh;
    SFX(tvlqg_sched_tables) t = SFX(sched_tables)(SFX(one)), bad = SFX(sched_tables)(SFX(one)),
                            huge = SFX(sched_tables)(SFX(big));
    T xhat[1], u1[1], work[TVLQG_SCHED_WORK_PRECOMPUTED(1U, 1U)], y[1] = {1.0}, x[1], u[1];
    uint32_t rows[1];
    memset(&fresh, 0, sizeof fresh);
    bad.steps = 0U;
    c.null_instance = SFX(tvlqg_sched_step)(NULL, y, 1U, x, u, NULL);
    c.not_initialized = SFX(tvlqg_sched_step)(&fresh, y, 1U, x, u, NULL);
    c.config = SFX(tvlqg_sched_init)(&s, &bad, xhat, u1, NULL, work, rows, NULL);
    assert_int_equal(SFX(tvlqg_sched_init)(&s, &t, xhat, u1, NULL, work, rows, NULL), TVLQG_OK);
    y[0] = (T)NAN;
    u[0] = 5.0;
    c.nonfinite_arg = SFX(tvlqg_sched_step)(&s, y, 1U, x, u, NULL);
    assert_true(u[0] == (T)0);
    y[0] = 1.0;
    assert_int_equal(SFX(tvlqg_sched_step)(&s, y, 1U, x, u, NULL), TVLQG_OK);
    assert_int_equal(SFX(tvlqg_sched_step)(&s, y, 1U, x, u, NULL), TVLQG_OK);
    u[0] = 5.0;
    c.past_horizon = SFX(tvlqg_sched_step)(&s, y, 1U, x, u, NULL);
    assert_true(u[0] == (T)0);
    assert_int_equal(SFX(tvlqg_sched_init)(&s, &huge, xhat, u1, NULL, work, rows, NULL), TVLQG_OK);
    xhat[0] = (T)BIG;
    c.nonfinite_result = SFX(tvlqg_sched_step)(&s, y, 1U, x, u, NULL);
    return c;
}
