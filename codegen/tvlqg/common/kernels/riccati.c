/* The backward recursions of tvlqg.design.shifted (S1)-(S2) and tvlqg.design.chandrasekhar
 * (C1)-(C3) as one compiled loop each (docs/derivation.md, "The compiled kernel"). Host code,
 * double precision, C99 and libc only (no libm: Omega is factored as L D L', without square
 * roots). The caller owns every buffer (the work areas too: tvlqg_k_*_work gives their sizes);
 * every array is row-major and contiguous. Each entry point returns TVLQG_K_OK or
 * TVLQG_K_OMEGA (Omega_k not positive definite, k in info[0]); a non-finite number is left to
 * the caller's check. Built by tvlqg.common.kernel with -ffp-contract=off: the same operations
 * in the same order on every machine, so the same bits whatever vector unit the compiler uses.
 */
#include <stddef.h>
#include <string.h>

#define TVLQG_K_OK 0
#define TVLQG_K_OMEGA 1

long tvlqg_k_version(void);
long tvlqg_k_shifted_work(long n, long m, long d, long mult);
long tvlqg_k_chandrasekhar_work(long n, long m, long d);
int tvlqg_k_shifted(long n, long m, long d, long steps, long mult, long constant,
                    const double *a, const double *abar, const double *b, const double *bbar,
                    const double *phi2, const double *wm, const double *wcov, const double *rho,
                    const double *q, const double *r, const double *pt,
                    double *sol, double *om, double *ring, double *c_at, double *trace_at,
                    double *work, long *info);
int tvlqg_k_chandrasekhar(long n, long m, long d, long steps,
                          const double *ft, const double *d0, const double *r, const double *q,
                          const double *pt, const double *wcov, const double *z0,
                          double *kgain, double *om, double *work, double *jout, long *info);

long tvlqg_k_version(void) { return 1L; }

/* L D L' of the symmetric m x m matrix s (its lower triangle read): l unit lower, dg the
 * pivots. Nonzero if a pivot is not positive (or not a number): s is not positive definite. */
static int ldl(size_t m, const double *s, double *l, double *dg)
{
    size_t i, j, t;
    for (j = 0; j < m; j++) {
        double v = s[j * m + j];
        for (t = 0; t < j; t++) {
            v -= l[j * m + t] * l[j * m + t] * dg[t];
        }
        if (!(v > 0.0)) {
            return 1;
        }
        dg[j] = v;
        l[j * m + j] = 1.0;
        for (i = j + 1; i < m; i++) {
            double w = s[i * m + j];
            for (t = 0; t < j; t++) {
                w -= l[i * m + t] * l[j * m + t] * dg[t];
            }
            l[i * m + j] = w / v;
        }
    }
    return 0;
}

/* x <- s^{-1} x for the m rows of x (each ncol long, ld apart), s = l diag(dg) l'. */
static void ldl_solve(size_t m, const double *l, const double *dg, double *x, size_t ncol,
                      size_t ld)
{
    size_t i, t, j;
    for (i = 0; i < m; i++) {
        double *xi = x + i * ld;
        for (t = 0; t < i; t++) {
            const double c = l[i * m + t];
            const double *xt = x + t * ld;
            for (j = 0; j < ncol; j++) {
                xi[j] -= c * xt[j];
            }
        }
    }
    for (i = 0; i < m; i++) {
        const double c = dg[i];
        double *xi = x + i * ld;
        for (j = 0; j < ncol; j++) {
            xi[j] /= c;
        }
    }
    for (i = m; i-- > 0;) {
        double *xi = x + i * ld;
        for (t = i + 1; t < m; t++) {
            const double c = l[t * m + i];
            const double *xt = x + t * ld;
            for (j = 0; j < ncol; j++) {
                xi[j] -= c * xt[j];
            }
        }
    }
}

/* out[j] += sum_l coef[l] rows[l ld + j] for j < len: the columns in blocks of JB held in
 * registers over the nl rows (l inner), then the rest one by one. With gcc or clang a block is
 * two vectors of 4 doubles (the compiler's vector extension: the plain loop would be
 * vectorized over l instead, in order, which is slower); the operations and their order are
 * the same either way: each out[j] is its own sum, taken over l. */
#define JB 8
#if defined(__GNUC__)
#if defined(__AVX__)
#define VW 4
#else
#define VW 2
#endif
#define NV (JB / VW)
typedef double tvlqg_vd __attribute__((vector_size(VW * sizeof(double))));
#define VLOAD(v, p) memcpy(&(v), (p), sizeof(tvlqg_vd))
#define VSTORE(p, v) memcpy((p), &(v), sizeof(tvlqg_vd))

static tvlqg_vd vsplat(double c)
{
    tvlqg_vd v;
    size_t t;
    for (t = 0; t < VW; t++) {
        v[t] = c;
    }
    return v;
}
#endif

static void combo(size_t len, size_t nl, const double *coef, const double *rows, size_t ld,
                  double *out)
{
    size_t j = 0, l, v;
#if defined(__GNUC__)
    for (; j + JB <= len; j += JB) {
        tvlqg_vd a[NV], r[NV];
        for (v = 0; v < NV; v++) {
            VLOAD(a[v], out + j + v * VW);
        }
        for (l = 0; l < nl; l++) {
            const tvlqg_vd cv = vsplat(coef[l]);
            for (v = 0; v < NV; v++) {
                VLOAD(r[v], rows + l * ld + j + v * VW);
                a[v] += cv * r[v];
            }
        }
        for (v = 0; v < NV; v++) {
            VSTORE(out + j + v * VW, a[v]);
        }
    }
#endif
    (void)v;
    for (; j < len; j++) {
        double a = out[j];
        for (l = 0; l < nl; l++) {
            a += coef[l] * rows[l * ld + j];
        }
        out[j] = a;
    }
}

/* combo for two output rows sharing the rows read (coef0, coef1: nl each). */
static void combo2(size_t len, size_t nl, const double *coef0, const double *coef1,
                   const double *rows, size_t ld, double *out0, double *out1)
{
    size_t j = 0, l, v;
#if defined(__GNUC__)
    for (; j + JB <= len; j += JB) {
        tvlqg_vd a[NV], b[NV], r[NV];
        for (v = 0; v < NV; v++) {
            VLOAD(a[v], out0 + j + v * VW);
            VLOAD(b[v], out1 + j + v * VW);
        }
        for (l = 0; l < nl; l++) {
            const tvlqg_vd cv0 = vsplat(coef0[l]), cv1 = vsplat(coef1[l]);
            for (v = 0; v < NV; v++) {
                VLOAD(r[v], rows + l * ld + j + v * VW);
                a[v] += cv0 * r[v];
                b[v] += cv1 * r[v];
            }
        }
        for (v = 0; v < NV; v++) {
            VSTORE(out0 + j + v * VW, a[v]);
            VSTORE(out1 + j + v * VW, b[v]);
        }
    }
#endif
    (void)v;
    for (; j < len; j++) {
        double a = out0[j], b = out1[j];
        for (l = 0; l < nl; l++) {
            a += coef0[l] * rows[l * ld + j];
            b += coef1[l] * rows[l * ld + j];
        }
        out0[j] = a;
        out1[j] = b;
    }
}

/* out[s] = sum_j rows[s ld + j] x[j] (j < len, in order) for s < nr: four sums at a time, so
 * that each is its own chain of additions in its own order and the four overlap. */
static void dots(size_t nr, size_t len, const double *rows, size_t ld, const double *x,
                 double *out)
{
    size_t s = 0, j;
    for (; s + 4 <= nr; s += 4) {
        const double *r0 = rows + s * ld, *r1 = r0 + ld, *r2 = r1 + ld, *r3 = r2 + ld;
        double a0 = 0.0, a1 = 0.0, a2 = 0.0, a3 = 0.0;
        for (j = 0; j < len; j++) {
            a0 += r0[j] * x[j];
            a1 += r1[j] * x[j];
            a2 += r2[j] * x[j];
            a3 += r3[j] * x[j];
        }
        out[s] = a0;
        out[s + 1] = a1;
        out[s + 2] = a2;
        out[s + 3] = a3;
    }
    for (; s < nr; s++) {
        double a = 0.0;
        for (j = 0; j < len; j++) {
            a += rows[s * ld + j] * x[j];
        }
        out[s] = a;
    }
}

/* ---------------------------------------------------------------- the shifted recursion */

long tvlqg_k_shifted_work(long n, long m, long d, long mult)
{
    const long p1 = n + 1, nu = p1 + (d + 1) * m, nz = nu - m;
    const long r = mult ? 2 * n + 1 : p1;
    return 3 * nz * nz + m * nu + 3 * r * nu + 2 * (2 * r + m) + 2 * m * m + m;
}

/* Fs_k = [F_k; Fb_k] and Gh_k = [F_k / 2; phi2 Fb_k / 2 + rho e0'] on zeta = [1; x; u_{k-d};
 * ...; u_k] (tvlqg.design.shifted.plant_rows), r x nu each. */
static void plant_rows(size_t n, size_t m, size_t d, size_t steps, size_t k, int mult,
                       const double *a, const double *abar, const double *b, const double *bbar,
                       const double *phi2, const double *wm, const double *rho,
                       double *fs, double *gh)
{
    const size_t p1 = n + 1, nu = p1 + (d + 1) * m, r = mult ? 2 * n + 1 : p1;
    size_t row, j, c, i;
    memset(fs, 0, r * nu * sizeof(double));
    fs[0] = 1.0;
    for (row = 0; row < n; row++) {
        double *f = fs + (1 + row) * nu;
        f[0] = wm[k * n + row];
        for (j = 0; j < n; j++) {
            f[1 + j] = a[(k * n + row) * n + j];
        }
        for (i = 0; i <= d; i++) { /* slot i is u_{k-d+i}, weighted by D_{d-i} */
            const double *bi = b + (((d - i) * steps + k) * n + row) * m;
            for (c = 0; c < m; c++) {
                f[p1 + i * m + c] = bi[c];
            }
        }
        if (mult) {
            double *g = fs + (p1 + row) * nu;
            for (j = 0; j < n; j++) {
                g[1 + j] = abar[(k * n + row) * n + j];
            }
            for (i = 0; i <= d; i++) {
                const double *bi = bbar + (((d - i) * steps + k) * n + row) * m;
                for (c = 0; c < m; c++) {
                    g[p1 + i * m + c] = bi[c];
                }
            }
        }
    }
    for (j = 0; j < p1 * nu; j++) {
        gh[j] = 0.5 * fs[j];
    }
    if (mult) {
        const double h = 0.5 * phi2[k];
        for (row = 0; row < n; row++) {
            const double *f = fs + (p1 + row) * nu;
            double *g = gh + (p1 + row) * nu;
            for (j = 0; j < nu; j++) {
                g[j] = h * f[j];
            }
            g[0] = rho[k * n + row];
        }
    }
}

/* Entry (i, j) of a symmetric matrix held by its lower triangle (row-major, ld columns). */
static double sym(const double *s, size_t ld, size_t i, size_t j)
{
    return i >= j ? s[i * ld + j] : s[j * ld + i];
}

/* The lower triangles of St_k and St_{k+P} agree bit for bit but for entry [0, 0]. */
static int same_lower(const double *s, const double *t, size_t nz)
{
    size_t i, j;
    for (i = 1; i < nz; i++) {
        for (j = 0; j <= i; j++) {
            if (s[i * nz + j] != t[i * nz + j]) {
                return 0;
            }
        }
    }
    return 1;
}

/* Row `row` (columns 0..row) of C = blockdiag(tr(S_xx w_cov), Q_k, 0) + E'Stt E. */
static void init_row(size_t row, size_t n, size_t m, size_t nz, size_t tail,
                     const double *s_next, const double *qk, double trace, double *out)
{
    size_t j;
    memset(out, 0, (row + 1) * sizeof(double));
    if (row >= tail) {
        const double *sr = s_next + (row - m) * nz;
        for (j = tail; j <= row; j++) {
            out[j] = sr[j - m];
        }
    } else if (row >= 1 && row <= n) {
        for (j = 1; j <= row; j++) {
            out[j] = qk[(row - 1) * n + j - 1];
        }
    } else if (row == 0) {
        out[0] = trace;
    }
}

/* The coefficients X[:, col] of a row of F'G + G'F = X'Y (X = [F; G], Y = [G; F]). */
static void xcol(size_t col, size_t r, size_t nu, const double *g, const double *fs, double *x)
{
    size_t l;
    for (l = 0; l < r; l++) {
        x[l] = fs[l * nu + col];
        x[r + l] = g[l * nu + col];
    }
}

/* (S1)-(S2) for k = steps-1 down to 0. sol: steps x m x nz (Omega^{-1} [sigma, L]); om: steps x
 * m x m (Omega_k, both triangles). With `constant` (every step's data alike but w_cov), c_at and
 * trace_at get c_k and tr(S_xx,k+1 w_cov_k), and the loop stops at the first k whose St_k and
 * gains equal those of step k+1 (period 1) or k+2 (period 2) bit for bit but for c: info[0] = k,
 * info[1] = the period (0 if it ran to k = 0), ring = St_k, St_{k+1}, St_{k+2} (lower
 * triangles, nz x nz each; ring[0] = St_0 when it ran to the end). */
int tvlqg_k_shifted(long n_, long m_, long d_, long steps_, long mult_, long constant_,
                    const double *a, const double *abar, const double *b, const double *bbar,
                    const double *phi2, const double *wm, const double *wcov, const double *rho,
                    const double *q, const double *r_, const double *pt,
                    double *sol, double *om, double *ring, double *c_at, double *trace_at,
                    double *work, long *info)
{
    const size_t n = (size_t)n_, m = (size_t)m_, d = (size_t)d_, steps = (size_t)steps_;
    const int mult = mult_ != 0, constant = constant_ != 0;
    const size_t p1 = n + 1, nu = p1 + (d + 1) * m, nz = nu - m, tail = p1 + m;
    const size_t r = mult ? 2 * n + 1 : p1, r2 = 2 * r;
    double *sbuf = work;                 /* 3 x nz x nz: St_{k+2}, St_{k+1}, St_k in turn */
    double *hl = sbuf + 3 * nz * nz;     /* m x nu: the last m rows of H */
    double *g = hl + m * nu;             /* 2r x nu: [G; F] */
    double *fs = g + r * nu;
    double *gh = fs + r * nu;            /* r x nu */
    double *x0 = gh + r * nu;            /* 2r + m: a row's coefficients */
    double *x1 = x0 + r2 + m;
    double *lf = x1 + r2 + m;            /* m x m */
    double *dg = lf + m * m;             /* m */
    double *omk = dg + m;                /* m x m */
    double *s_next = sbuf, *s_new = sbuf + nz * nz, *s_prev2 = sbuf + 2 * nz * nz;
    size_t i, j, l, c, kk;
    long done = 0;
    info[0] = -1;
    info[1] = 0;
    memset(s_next, 0, nz * nz * sizeof(double));
    for (i = 0; i < n; i++) {
        for (j = 0; j <= i; j++) {
            s_next[(1 + i) * nz + 1 + j] = pt[i * n + j];
        }
    }
    for (kk = steps; kk-- > 0;) {
        const size_t k = kk;
        double *solk = sol + k * m * nz;
        const double *qk = q + k * n * n;
        double trace = 0.0;
        if (!constant || k == steps - 1) {
            plant_rows(n, m, d, steps, k, mult, a, abar, b, bbar, phi2, wm, rho, fs, gh);
        }
        /* G = [Sp Gh_p; S_xx Gh_b] + [0, Spt] */
        for (l = 0; l < p1; l++) {
            double *gl = g + l * nu;
            for (i = 0; i < p1; i++) {
                x0[i] = sym(s_next, nz, l, i);
            }
            memset(gl, 0, nu * sizeof(double));
            combo(nu, p1, x0, gh, nu, gl);
            for (j = tail; j < nu; j++) {
                gl[j] += s_next[(p1 + j - tail) * nz + l];
            }
        }
        for (l = 0; mult && l < n; l++) {
            double *gl = g + (p1 + l) * nu;
            for (i = 0; i < n; i++) {
                x0[i] = sym(s_next, nz, 1 + l, 1 + i);
            }
            memset(gl, 0, nu * sizeof(double));
            combo(nu, n, x0, gh + p1 * nu, nu, gl);
        }
        /* tr(S_xx w_cov_k) */
        for (i = 0; i < n; i++) {
            const double *w = wcov + (k * n + i) * n;
            const double *sx = s_next + (1 + i) * nz + 1;
            for (j = 0; j < i; j++) {
                trace += sx[j] * (2.0 * w[j]);
            }
            trace += sx[i] * w[i];
        }
        /* H = C + F'G + G'F (lower triangle): the last m rows, then Omega and
         * Omega^{-1} [sigma, L]; a row of H is sum_l X[l][row] Y[l][:] with Y = [G; F],
         * X = [F; G] */
        for (c = 0; c < m; c++) {
            const size_t row = nz + c;
            double *hr = hl + c * nu;
            init_row(row, n, m, nz, tail, s_next, qk, trace, hr);
            xcol(row, r, nu, g, fs, x0);
            combo(row + 1, r2, x0, g, nu, hr);
        }
        for (i = 0; i < m; i++) {
            for (j = 0; j <= i; j++) {
                const double v = r_[(k * m + i) * m + j] + hl[i * nu + nz + j];
                omk[i * m + j] = v;
                omk[j * m + i] = v;
            }
        }
        if (ldl(m, omk, lf, dg)) {
            info[0] = (long)k;
            return TVLQG_K_OMEGA;
        }
        memcpy(om + k * m * m, omk, m * m * sizeof(double));
        for (c = 0; c < m; c++) {
            memcpy(solk + c * nz, hl + c * nu, nz * sizeof(double));
        }
        ldl_solve(m, lf, dg, solk, nz, nz);
        /* St_k = H_rest,rest - [sigma, L]' Omega^{-1} [sigma, L], two rows at a time */
        for (i = 0; i < nz; i += 2) {
            double *o0 = s_new + i * nz;
            init_row(i, n, m, nz, tail, s_next, qk, trace, o0);
            xcol(i, r, nu, g, fs, x0);
            for (c = 0; c < m; c++) {
                x0[r2 + c] = -hl[c * nu + i];
            }
            if (i + 1 < nz) {
                double *o1 = o0 + nz;
                init_row(i + 1, n, m, nz, tail, s_next, qk, trace, o1);
                xcol(i + 1, r, nu, g, fs, x1);
                for (c = 0; c < m; c++) {
                    x1[r2 + c] = -hl[c * nu + i + 1];
                }
                combo2(i + 1, r2, x0, x1, g, nu, o0, o1);
                combo2(i + 1, m, x0 + r2, x1 + r2, solk, nz, o0, o1);
                combo(1, r2, x1, g + i + 1, nu, o1 + i + 1);
                combo(1, m, x1 + r2, solk + i + 1, nz, o1 + i + 1);
            } else {
                combo(i + 1, r2, x0, g, nu, o0);
                combo(i + 1, m, x0 + r2, solk, nz, o0);
            }
        }
        if (constant) {
            size_t period;
            c_at[k] = s_new[0];
            trace_at[k] = trace;
            for (period = 1; period <= 2 && !done; period++) {
                const double *older = period == 1 ? s_next : s_prev2;
                if (k + period < steps && same_lower(s_new, older, nz)) {
                    size_t t;
                    int equal = 1;
                    for (t = 0; t < m * nz; t++) {
                        if (solk[t] != sol[(k + period) * m * nz + t]) {
                            equal = 0;
                            break;
                        }
                    }
                    if (equal) {
                        info[0] = (long)k;
                        info[1] = (long)period;
                        done = 1;
                    }
                }
            }
        }
        {   /* rotate: St_{k+2} <- St_{k+1} <- St_k */
            double *t = s_prev2;
            s_prev2 = s_next;
            s_next = s_new;
            s_new = t;
        }
        if (done) {
            break;
        }
    }
    /* ring = St_k, St_{k+1}, St_{k+2} (the last three computed; St_0 first if it ran out) */
    memcpy(ring, s_next, nz * nz * sizeof(double));
    memcpy(ring + nz * nz, s_prev2, nz * nz * sizeof(double));
    memcpy(ring + 2 * nz * nz, s_new, nz * nz * sizeof(double));
    if (!done) {
        info[0] = 0;
    }
    return TVLQG_K_OK;
}

/* ------------------------------------------------------------ the Chandrasekhar recursion */

long tvlqg_k_chandrasekhar_work(long n, long m, long d)
{
    const long nt = n + 1 + d * m, r = 2 * n;
    return r * nt + r * (m + nt) + r * r + m * r + m * (m + nt) + m * (nt + r) + m * m + m
           + n * m + n * n + n * r + r + 2 * m + r + n;
}

/* (C1)-(C3) for k = steps-1 down to 0 on zt = [1; x; u_{k-d}; ...; u_{k-1}] (nt = n + 1 + d m):
 * ft = [w_mean, A, D_d, ..., D_1] (n x nt), d0 = D_0 (n x m), r, q, pt the constant weights,
 * wcov steps x n x n, z0 = zt_0. kgain: steps x m x nt (K_k), om: steps x m x m (Omega_k),
 * jout[0] = J* = zt_0'St_0 zt_0 + sum_k tr(S_xx,k+1 w_cov_k). The increments dS_k = Y Sig Y' are
 * kept transposed (yt = Y', r x nt) so that every long loop runs over nt. */
int tvlqg_k_chandrasekhar(long n_, long m_, long d_, long steps_,
                          const double *ft, const double *d0, const double *r_, const double *q,
                          const double *pt, const double *wcov, const double *z0,
                          double *kgain, double *om, double *work, double *jout, long *info)
{
    const size_t n = (size_t)n_, m = (size_t)m_, d = (size_t)d_, steps = (size_t)steps_;
    const size_t p1 = n + 1, nt = p1 + d * m, r = 2 * n, mt = m + nt;
    double *yt = work;                /* r x nt: Y' */
    double *zt = yt + r * nt;         /* r x (m + nt): [Bt'Y; At'Y]' */
    double *sig = zt + r * mt;        /* r x r */
    double *bys = sig + r * r;        /* m x r: (Bt'Y) Sig */
    double *ol = bys + m * r;         /* m x (m + nt): [Omega | L] */
    double *x = ol + m * mt;          /* m x (nt + r): Omega^{-1} [L | (Bt'Y) Sig] */
    double *lf = x + m * (nt + r);    /* m x m */
    double *dg = lf + m * m;          /* m */
    double *pd = dg + m;              /* n x m: P D_0 */
    double *sxx = pd + n * m;         /* n x n: S_xx,k+1 */
    double *ys = sxx + n * n;         /* n x r: Yx Sig */
    double *yz = ys + n * r;          /* r: Y'z0 */
    double *neg = yz + r;             /* m: -(Bt'Y)[:, s] */
    double *neg2 = neg + m;           /* m: the same for row s + 1 */
    double *col = neg2 + m;           /* r: a column */
    double *dxx = col + r;            /* n: a row of dS[x, x] */
    double jz = 0.0, jw = 0.0;
    size_t i, j, c, s, t, kk;
    const size_t last = steps - 1;
    info[0] = -1;
    /* step N: Omega_N = R + D0'P D0, L_N = D0'P Ft, Sig = blockdiag(Q - P, P - PD Omega^{-1} PD') */
    for (i = 0; i < n; i++) {
        for (c = 0; c < m; c++) {
            double v = 0.0;
            for (t = 0; t < n; t++) {
                v += pt[i * n + t] * d0[t * m + c];
            }
            pd[i * m + c] = v;
        }
    }
    for (i = 0; i < m; i++) {
        for (j = 0; j < m; j++) {
            double v = 0.0;
            for (t = 0; t < n; t++) {
                v += d0[t * m + i] * pd[t * m + j];
            }
            ol[i * mt + j] = r_[i * m + j] + v;
        }
        for (j = 0; j < nt; j++) {
            double v = 0.0;
            for (t = 0; t < n; t++) {
                v += pd[t * m + i] * ft[t * nt + j];
            }
            ol[i * mt + m + j] = v;
        }
    }
    for (i = 0; i < m; i++) {
        for (j = 0; j < m; j++) {
            om[(last * m + i) * m + j] = ol[i * mt + j];
            lf[i * m + j] = ol[i * mt + j];
        }
    }
    if (ldl(m, lf, lf, dg)) {
        info[0] = (long)last;
        return TVLQG_K_OMEGA;
    }
    for (c = 0; c < m; c++) { /* x = Omega_N^{-1} [L_N | D0'P] */
        memcpy(x + c * (nt + r), ol + c * mt + m, nt * sizeof(double));
        for (t = 0; t < n; t++) {
            x[c * (nt + r) + nt + t] = pd[t * m + c];
        }
    }
    ldl_solve(m, lf, dg, x, nt + n, nt + r);
    for (c = 0; c < m; c++) {
        memcpy(kgain + (last * m + c) * nt, x + c * (nt + r), nt * sizeof(double));
    }
    memset(yt, 0, r * nt * sizeof(double));
    memset(sig, 0, r * r * sizeof(double));
    for (s = 0; s < n; s++) {
        yt[s * nt + 1 + s] = 1.0;
        memcpy(yt + (n + s) * nt, ft + s * nt, nt * sizeof(double));
        for (t = 0; t < n; t++) {
            double v = 0.0;
            for (c = 0; c < m; c++) {
                v += pd[s * m + c] * x[c * (nt + r) + nt + t];
            }
            sig[s * r + t] = q[s * n + t] - pt[s * n + t];
            sig[(n + s) * r + n + t] = pt[s * n + t] - v;
        }
    }
    for (i = 0; i < n * n; i++) {
        sxx[i] = pt[i];
    }
    for (kk = steps; kk-- > 0;) {
        const size_t k = kk;
        const double *kprev = kgain + (k + 1) * m * nt;
        if (k < last) {
            /* tr(S_xx,k+1 w_cov_k), S_xx,k+1 = P + sum_{j > k} dS_j[x, x] */
            for (i = 0; i < n * n; i++) {
                jw += sxx[i] * wcov[k * n * n + i];
            }
            /* Z' = (Fp'Y[:p1])' plus the shift: [Bt'Y; At'Y]' */
            for (s = 0; s < r; s++) {
                const double *y = yt + s * nt;
                double *zs = zt + s * mt;
                for (c = 0; c < m; c++) {
                    zs[c] = y[nt - m + c];
                }
                zs[m] = y[0];
                for (j = m + 1; j < mt; j++) {
                    zs[j] = 0.0;
                }
                combo(m, n, y + 1, d0, m, zs);
            }
            for (s = 0; s < r; s += 2) { /* r = 2n: in pairs of rows sharing the reads of Ft */
                combo2(nt, n, yt + s * nt + 1, yt + (s + 1) * nt + 1, ft, nt, zt + s * mt + m,
                       zt + (s + 1) * mt + m);
            }
            for (s = 0; s < r; s++) {
                const double *y = yt + s * nt;
                double *zs = zt + s * mt;
                for (j = 0; j + p1 + m < nt; j++) {
                    zs[m + p1 + m + j] += y[p1 + j];
                }
            }
            /* (C1): [Omega | L] += (Bt'Y) Sig Z' */
            for (c = 0; c < m; c++) {
                for (s = 0; s < r; s++) {
                    col[s] = zt[s * mt + c];
                }
                memset(bys + c * r, 0, r * sizeof(double));
                combo(r, r, col, sig, r, bys + c * r);
                combo(mt, r, bys + c * r, zt, mt, ol + c * mt);
            }
            for (i = 0; i < m; i++) {
                for (j = 0; j < m; j++) {
                    om[(k * m + i) * m + j] = ol[i * mt + j];
                }
            }
            if (ldl(m, om + k * m * m, lf, dg)) {
                info[0] = (long)k;
                return TVLQG_K_OMEGA;
            }
            /* (C2): x = Omega_k^{-1} [L_k | (Bt'Y) Sig] */
            for (c = 0; c < m; c++) {
                memcpy(x + c * (nt + r), ol + c * mt + m, nt * sizeof(double));
                memcpy(x + c * (nt + r) + nt, bys + c * r, r * sizeof(double));
            }
            ldl_solve(m, lf, dg, x, nt + r, nt + r);
            /* (C3): Y <- At'Y - K_{k+1}'(Bt'Y), Sig <- Sig - ((Bt'Y) Sig)' Omega^{-1} (Bt'Y) Sig */
            for (s = 0; s < r; s += 2) { /* pairs of rows sharing the reads of K_{k+1} */
                double *y = yt + s * nt;
                const double *zs = zt + s * mt;
                memcpy(y, zs + m, nt * sizeof(double));
                memcpy(y + nt, zs + mt + m, nt * sizeof(double));
                for (c = 0; c < m; c++) {
                    neg[c] = -zs[c];
                    neg2[c] = -zs[mt + c];
                }
                combo2(nt, m, neg, neg2, kprev, nt, y, y + nt);
            }
            for (s = 0; s < r; s++) {
                for (c = 0; c < m; c++) {
                    neg[c] = -bys[c * r + s];
                }
                combo(r, m, neg, x + nt, nt + r, sig + s * r);
            }
            for (c = 0; c < m; c++) {
                memcpy(kgain + (k * m + c) * nt, x + c * (nt + r), nt * sizeof(double));
            }
        }
        /* J: zt_0' dS_k zt_0 = (Y'z0)' Sig (Y'z0); dS_k[x, x] = Yx Sig Yx' into S_xx */
        dots(r, nt, yt, nt, z0, yz);
        for (s = 0; s < r; s++) {
            double v = 0.0;
            for (t = 0; t < r; t++) {
                v += sig[s * r + t] * yz[t];
            }
            jz += yz[s] * v;
        }
        if (k > 0) {
            for (i = 0; i < n; i++) {
                double *yr = ys + i * r;
                for (s = 0; s < r; s++) {
                    col[s] = yt[s * nt + 1 + i];
                }
                memset(yr, 0, r * sizeof(double));
                combo(r, r, col, sig, r, yr);
                memset(dxx, 0, n * sizeof(double));
                combo(n, r, yr, yt + 1, nt, dxx);
                for (j = 0; j < n; j++) {
                    sxx[i * n + j] += dxx[j];
                }
            }
        }
    }
    {   /* x0'P x0 + tr(P w_cov_N) */
        double v = 0.0;
        for (i = 0; i < n; i++) {
            for (j = 0; j < n; j++) {
                v += z0[1 + i] * pt[i * n + j] * z0[1 + j];
                jw += pt[i * n + j] * wcov[last * n * n + i * n + j];
            }
        }
        jout[0] = v + jz + jw;
    }
    return TVLQG_K_OK;
}
