/**
 * @file tvlqg_sched.c
 * @brief The scheduled estimator-controller step of tvlqg_sched.h (operation order there).
 */
#include "tvlqg_sched.h"

#define TVLQG_SCHED_READY 0x53434844UL /* "SCHD" */
/* LDL' pivot d_j must exceed this times V_jj (V >= N Qv N' > 0 for a valid spec) */
#define TVLQG_SCHED_PIVOT_RTOL 1.4210854715202004e-14 /* 2^-46 */

static int finite(double v) { return (v - v) == 0.0; }

int tvlqg_sched_is_on(const tvlqg_sched_tables *tab, uint32_t t, uint32_t j)
{
    size_t bytes;
    if (tab == NULL || tab->sched == NULL || t >= tab->steps || j >= tab->sensors) {
        return 0;
    }
    bytes = ((size_t)tab->sensors + 7U) / 8U;
    return (tab->sched[(size_t)t * bytes + j / 8U] >> (j % 8U)) & 1U;
}

static void control(const tvlqg_sched_tables *tab, uint32_t t, const double *xhat, double *u1)
{
    uint32_t i, j;
    for (i = 0; i < tab->m; ++i) {
        if (t < tab->steps) {
            const double *row = tab->Kc + ((size_t)t * tab->m + i) * tab->n;
            double acc = 0.0;
            for (j = 0; j < tab->n; ++j) {
                acc = acc + row[j] * xhat[j];
            }
            u1[i] = -acc;
        } else {
            u1[i] = 0.0;
        }
    }
}

tvlqg_sched_status tvlqg_sched_init(tvlqg_sched *s, const tvlqg_sched_tables *tab, double *xhat,
                                    double *u1, double *Q, double *work, uint32_t *rows,
                                    double *u1_out)
{
    uint32_t i;
    if (s == NULL || tab == NULL || xhat == NULL || u1 == NULL || work == NULL) {
        return TVLQG_SCHED_ERR_NULL;
    }
    s->ready = 0U;
    if (tab->n == 0U || tab->steps == 0U || tab->sensors == 0U || tab->m > TVLQG_SCHED_MAX_INPUTS ||
        tab->sensors > TVLQG_SCHED_MAX_SENSORS || tab->A == NULL || tab->m0 == NULL ||
        tab->sched == NULL || (tab->m > 0U && (tab->B == NULL || tab->Kc == NULL)) ||
        (tab->p > 0U && (tab->C == NULL || tab->row_sensor == NULL || rows == NULL))) {
        return TVLQG_SCHED_ERR_CONFIG;
    }
    for (i = 0; i < tab->p; ++i) {
        if (tab->row_sensor[i] >= tab->sensors) {
            return TVLQG_SCHED_ERR_CONFIG;
        }
    }
    if (tab->mode == (uint32_t)TVLQG_SCHED_LEAN) {
        if (tab->p > 0U && tab->Kf == NULL) {
            return TVLQG_SCHED_ERR_CONFIG;
        }
    } else if (tab->mode == (uint32_t)TVLQG_SCHED_EXACT) {
        if (Q == NULL || tab->MQM == NULL || tab->Q0 == NULL ||
            (tab->p > 0U && (tab->S == NULL || tab->R == NULL))) {
            return TVLQG_SCHED_ERR_CONFIG;
        }
    } else {
        return TVLQG_SCHED_ERR_CONFIG;
    }
    s->tab = tab;
    s->t = 0U;
    s->xhat = xhat;
    s->u1 = u1;
    s->Q = Q;
    s->work = work;
    s->rows = rows;
    for (i = 0; i < tab->n; ++i) {
        xhat[i] = tab->m0[i];
    }
    if (tab->mode == (uint32_t)TVLQG_SCHED_EXACT) {
        for (i = 0; i < tab->n * tab->n; ++i) {
            Q[i] = tab->Q0[i];
        }
    }
    control(tab, 0U, xhat, u1);
    if (u1_out != NULL) {
        for (i = 0; i < tab->m; ++i) {
            u1_out[i] = u1[i];
        }
    }
    s->ready = (uint32_t)TVLQG_SCHED_READY;
    return TVLQG_SCHED_OK;
}

/* exact mode, steps 2 of the file doc: gain K [n][q] into k (the correction) and Q' into Qn */
static tvlqg_sched_status exact_update(const tvlqg_sched *s, uint32_t q, const double *e,
                                       double *k, double *Qn, double *wk)
{
    const tvlqg_sched_tables *tab = s->tab;
    const uint32_t n = tab->n, p = tab->p;
    const uint32_t *r = s->rows;
    const double *Q = s->Q, *A = tab->A;
    double *P = wk, *V = P + (size_t)n * p, *L = V + (size_t)p * p, *d = L + (size_t)p * p;
    double *W = d + p, *G = W + (size_t)n * n, *K = G + (size_t)n * p, *z = K + (size_t)n * p;
    uint32_t i, j, a, b, c;

    for (i = 0; i < n; ++i) {
        for (a = 0; a < q; ++a) {
            double acc = 0.0;
            for (j = 0; j < n; ++j) {
                acc = acc + Q[(size_t)i * n + j] * tab->C[(size_t)r[a] * n + j];
            }
            P[(size_t)i * q + a] = acc;
        }
    }
    for (a = 0; a < q; ++a) {
        for (b = 0; b <= a; ++b) {
            double acc = 0.0;
            for (i = 0; i < n; ++i) {
                acc = acc + tab->C[(size_t)r[a] * n + i] * P[(size_t)i * q + b];
            }
            V[(size_t)a * q + b] = acc + tab->R[(size_t)r[a] * p + r[b]];
        }
    }
    for (i = 0; i < n; ++i) {
        for (j = 0; j < n; ++j) {
            double acc = 0.0;
            for (c = 0; c < n; ++c) {
                acc = acc + Q[(size_t)i * n + c] * A[(size_t)j * n + c];
            }
            W[(size_t)i * n + j] = acc;
        }
    }
    for (i = 0; i < n; ++i) {
        for (a = 0; a < q; ++a) {
            double acc = 0.0;
            for (j = 0; j < n; ++j) {
                acc = acc + A[(size_t)i * n + j] * P[(size_t)j * q + a];
            }
            G[(size_t)i * q + a] = acc + tab->S[(size_t)i * p + r[a]];
        }
    }
    /* LDL' of V (lower triangle), no pivoting: V >= N Qv N' > 0 */
    for (j = 0; j < q; ++j) {
        double acc = V[(size_t)j * q + j];
        for (c = 0; c < j; ++c) {
            acc = acc - (L[(size_t)j * q + c] * L[(size_t)j * q + c]) * d[c];
        }
        if (!finite(acc) || !(acc > TVLQG_SCHED_PIVOT_RTOL * V[(size_t)j * q + j])) {
            return TVLQG_SCHED_ERR_SINGULAR;
        }
        d[j] = acc;
        for (i = j + 1U; i < q; ++i) {
            double v = V[(size_t)i * q + j];
            for (c = 0; c < j; ++c) {
                v = v - (L[(size_t)i * q + c] * L[(size_t)j * q + c]) * d[c];
            }
            L[(size_t)i * q + j] = v / acc;
        }
    }
    /* K_i. = V^{-1} G_i. (V symmetric): forward, diagonal, backward */
    for (i = 0; i < n; ++i) {
        for (a = 0; a < q; ++a) {
            double acc = G[(size_t)i * q + a];
            for (c = 0; c < a; ++c) {
                acc = acc - L[(size_t)a * q + c] * z[c];
            }
            z[a] = acc;
        }
        for (a = 0; a < q; ++a) {
            z[a] = z[a] / d[a];
        }
        for (a = q; a-- > 0U;) {
            double acc = z[a];
            for (c = a + 1U; c < q; ++c) {
                acc = acc - L[(size_t)c * q + a] * K[(size_t)i * q + c];
            }
            K[(size_t)i * q + a] = acc;
        }
    }
    for (i = 0; i < n; ++i) {
        double acc = 0.0;
        for (a = 0; a < q; ++a) {
            acc = acc + K[(size_t)i * q + a] * e[a];
        }
        k[i] = acc;
    }
    for (i = 0; i < n; ++i) {
        for (j = 0; j <= i; ++j) {
            double aqa = 0.0, kg = 0.0, v;
            for (c = 0; c < n; ++c) {
                aqa = aqa + A[(size_t)i * n + c] * W[(size_t)c * n + j];
            }
            for (a = 0; a < q; ++a) {
                kg = kg + K[(size_t)i * q + a] * G[(size_t)j * q + a];
            }
            v = (aqa + tab->MQM[(size_t)i * n + j]) - kg;
            Qn[(size_t)i * n + j] = v;
            Qn[(size_t)j * n + i] = v;
        }
    }
    return TVLQG_SCHED_OK;
}

tvlqg_sched_status tvlqg_sched_update(tvlqg_sched *s, const double *y, uint32_t mask,
                                      double *xhat_out, double *u1_out)
{
    const tvlqg_sched_tables *tab;
    uint32_t i, j, a, q = 0U, n, p, on = 0U;
    int missing = 0;
    double *e, *xn, *k, *Qn = NULL, *wk = NULL, unew[TVLQG_SCHED_MAX_INPUTS];

    if (s == NULL) {
        return TVLQG_SCHED_ERR_NULL;
    }
    if (s->ready != (uint32_t)TVLQG_SCHED_READY) {
        return TVLQG_SCHED_ERR_NOT_INITIALIZED;
    }
    tab = s->tab;
    n = tab->n;
    p = tab->p;
    if (s->t >= tab->steps) {
        return TVLQG_SCHED_ERR_PAST_HORIZON;
    }
    if (tab->sensors < 32U && (mask >> tab->sensors) != 0U) {
        return TVLQG_SCHED_ERR_MASK;
    }
    for (j = 0; j < tab->sensors; ++j) {
        if (tvlqg_sched_is_on(tab, s->t, j)) {
            on |= (uint32_t)1U << j;
        }
    }
    missing = (on & ~mask) != 0U;
    if (y == NULL && (on & mask) != 0U) {
        return TVLQG_SCHED_ERR_NULL;
    }
    if (!(tab->mode == (uint32_t)TVLQG_SCHED_LEAN && missing)) {
        for (i = 0; i < p; ++i) {
            if (((on & mask) >> tab->row_sensor[i]) & 1U) {
                s->rows[q++] = i;
            }
        }
    }
    e = s->work;
    if (tab->mode == (uint32_t)TVLQG_SCHED_EXACT) {
        wk = e + p;
        xn = wk + 3U * (size_t)n * p + 2U * (size_t)p * p + 2U * (size_t)p + (size_t)n * n;
        Qn = xn + n;
        k = Qn + (size_t)n * n;
    } else {
        xn = e + p;
        k = xn + n;
    }
    for (a = 0; a < q; ++a) {
        double acc = 0.0, v = y[s->rows[a]];
        if (!finite(v)) {
            return TVLQG_SCHED_ERR_NONFINITE_Y;
        }
        for (j = 0; j < n; ++j) {
            acc = acc + tab->C[(size_t)s->rows[a] * n + j] * s->xhat[j];
        }
        e[a] = v - acc;
    }
    if (tab->mode == (uint32_t)TVLQG_SCHED_EXACT) {
        tvlqg_sched_status st = exact_update(s, q, e, k, Qn, wk);
        if (st != TVLQG_SCHED_OK) {
            return st;
        }
    } else {
        for (i = 0; i < n; ++i) {
            double acc = 0.0;
            const double *row = tab->Kf + ((size_t)s->t * n + i) * p;
            for (a = 0; a < q; ++a) {
                acc = acc + row[s->rows[a]] * e[a];
            }
            k[i] = acc;
        }
    }
    for (i = 0; i < n; ++i) {
        double ax = 0.0, bu = 0.0;
        for (j = 0; j < n; ++j) {
            ax = ax + tab->A[(size_t)i * n + j] * s->xhat[j];
        }
        for (j = 0; j < tab->m; ++j) {
            bu = bu + tab->B[(size_t)i * tab->m + j] * s->u1[j];
        }
        xn[i] = (ax + bu) + k[i];
        if (!finite(xn[i])) {
            return TVLQG_SCHED_ERR_NONFINITE_EST;
        }
    }
    if (Qn != NULL) {
        for (i = 0; i < n * n; ++i) {
            if (!finite(Qn[i])) {
                return TVLQG_SCHED_ERR_NONFINITE_EST;
            }
        }
    }
    control(tab, s->t + 1U, xn, unew);
    for (i = 0; i < tab->m; ++i) {
        if (!finite(unew[i])) {
            return TVLQG_SCHED_ERR_NONFINITE_EST;
        }
    }
    /* commit */
    for (i = 0; i < n; ++i) {
        s->xhat[i] = xn[i];
    }
    if (Qn != NULL) {
        for (i = 0; i < n * n; ++i) {
            s->Q[i] = Qn[i];
        }
    }
    for (i = 0; i < tab->m; ++i) {
        s->u1[i] = unew[i];
    }
    s->t += 1U;
    if (xhat_out != NULL) {
        for (i = 0; i < n; ++i) {
            xhat_out[i] = s->xhat[i];
        }
    }
    if (u1_out != NULL) {
        for (i = 0; i < tab->m; ++i) {
            u1_out[i] = s->u1[i];
        }
    }
    return (tab->mode == (uint32_t)TVLQG_SCHED_LEAN && missing) ? TVLQG_SCHED_DEGRADED
                                                                 : TVLQG_SCHED_OK;
}
