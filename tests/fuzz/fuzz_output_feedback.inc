/*
 * fuzz_output_feedback.inc: the fuzz driver for one generated output-feedback controller
 * (estimator chained with the law, runtime_c/tvlqg_est.h), included by fuzz_runtime.c after it
 * defines
 *   FO_P(x)   the controller's lower-case names (prefix_##x)
 *   FO_N, FO_M, FO_Q   sizes; FO_FULL 1 if the covariance is carried (full mode)
 *   FO_T      the scalar type
 *
 * No reference model here (the estimator's golden model is the Python one, compared bit for bit
 * by tvlqg verify); the checks are the documented contract of tvlqg_est.h: a known status of the
 * one tvlqg_status enum (tvlqg_status.h); TVLQG_ERR_NONFINITE_ARG exactly when a given
 * measurement has a NaN or infinite entry; on
 * success u, x_hat (and Sigma, exactly symmetric) finite; on any error u all zeros and nothing
 * changed in the controller, the estimator, x_hat or Sigma (the scratch `work` may change).
 */

static int FO_P(fo_finite)(const FO_T *v, uint32_t count)
{
    uint32_t i;
    for (i = 0U; i < count; ++i) {
        if (!isfinite(v[i])) {
            return 0;
        }
    }
    return 1;
}

static int FO_P(fo_known_status)(tvlqg_status s)
{
    return s >= TVLQG_OK && s <= TVLQG_ERR_MASK
        && strcmp(tvlqg_status_name(s), "unknown status") != 0;
}

static void FO_P(fo_step)(FO_P(of) *of, int *initialised, const FO_T *z)
{
    unsigned char before[offsetof(FO_P(of), work)];
    FO_T u[FO_M];
    tvlqg_status got;
    uint32_t i;

    for (i = 0U; i < FO_M; ++i) {
        u[i] = (FO_T)12345;
    }
    (void)memcpy(before, of, sizeof before);
    got = FO_P(of_step)(of, z, u);
    FZ_CHECK(FO_P(fo_known_status)(got));
    if (!*initialised) {
        FZ_CHECK(got == TVLQG_ERR_NOT_INITIALIZED);
    } else {
        /* a NaN or infinite measurement is refused as such, before any arithmetic */
        FZ_CHECK((got == TVLQG_ERR_NONFINITE_ARG) == (z != NULL && !FO_P(fo_finite)(z, FO_Q)));
    }
    if (got == TVLQG_OK) {
        FZ_CHECK(FO_P(fo_finite)(u, FO_M));
        FZ_CHECK(FO_P(fo_finite)(of->xhat, FO_N));
#if FO_FULL
        FZ_CHECK(FO_P(fo_finite)(of->Sigma, FO_N * FO_N));
        for (i = 0U; i < FO_N * FO_N; ++i) {
            FZ_CHECK(memcmp(&of->Sigma[i], &of->Sigma[(i % FO_N) * FO_N + i / FO_N],
                            sizeof(FO_T)) == 0);
        }
#endif
        return;
    }
    FZ_CHECK(memcmp(before, of, sizeof before) == 0);
    if (got != TVLQG_ERR_NOT_INITIALIZED) {
        for (i = 0U; i < FO_M; ++i) {
            FZ_CHECK(u[i] == (FO_T)0);
        }
    }
}

static FO_T FO_P(fo_scalar)(fz_reader *r, int special)
{
    FO_T v;
    if (special) {
        static const double table[] = {0.0, -0.0, 1.0, -1.0, 1e-30, 1e30, -1e30, 1e300,
                                       4.9406564584124654e-324, 3.4028234663852886e38};
        uint8_t c = fz_byte(r);
        if (c % 13U == 10U) {
            return (FO_T)NAN;
        }
        if (c % 13U == 11U) {
            return (FO_T)INFINITY;
        }
        if (c % 13U == 12U) {
            return -(FO_T)INFINITY;
        }
        return (FO_T)table[c % 13U];
    }
    fz_bytes(r, &v, sizeof v);
    return v;
}

/* One operation: init, a step with raw or special measurements, a missing sample (z = NULL),
 * a NULL instance or output, a burst of steps (past the horizon), or forgetting the instance. */
static void FO_P(fo_op)(FO_P(of) *of, int *initialised, unsigned action, fz_reader *r)
{
    FO_T z[FO_Q];
    uint32_t i, count;

    switch (action) {
    case 0U:
        FZ_CHECK(FO_P(of_init)(of) == TVLQG_OK);
        *initialised = 1;
        break;
    case 1U:
    case 2U:
        for (i = 0U; i < FO_Q; ++i) {
            z[i] = FO_P(fo_scalar)(r, action == 2U);
        }
        FO_P(fo_step)(of, initialised, z);
        break;
    case 3U:
        FO_P(fo_step)(of, initialised, NULL);
        break;
    case 4U:
        for (i = 0U; i < FO_Q; ++i) {
            z[i] = FO_P(fo_scalar)(r, 1);
        }
        FZ_CHECK(FO_P(of_step)(NULL, z, z) == TVLQG_ERR_NULL);
        FZ_CHECK(FO_P(of_init)(NULL) != TVLQG_OK);
        if (*initialised) {
            unsigned char before[offsetof(FO_P(of), work)];
            (void)memcpy(before, of, sizeof before);
            FZ_CHECK(FO_P(of_step)(of, z, NULL) == TVLQG_ERR_NULL);
            FZ_CHECK(memcmp(before, of, sizeof before) == 0);
        }
        break;
    case 5U:
        count = 2U * (uint32_t)fz_byte(r);
        for (i = 0U; i < FO_Q; ++i) {
            z[i] = FO_P(fo_scalar)(r, 1);
        }
        for (i = 0U; i < count; ++i) {
            FO_P(fo_step)(of, initialised, (i % 3U == 2U) ? NULL : z);
        }
        break;
    default:
        (void)memset(of, 0, sizeof *of);
        *initialised = 0;
        break;
    }
}
