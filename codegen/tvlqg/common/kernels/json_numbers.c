/* The JSON text of a float64 array as Python writes json.dumps(a.tolist()): nested lists, ", "
 * between items, each number as repr(float) (docs/derivation.md, "The compiled kernel").
 *
 * A finite double v = c 2^q rounds back from every real in R = [(c - 1/2) 2^q, (c + 1/2) 2^q]
 * ((c - 1/4) 2^q below when c = 2^52 and q > -1074), the ends included iff c is even. Its
 * text is the decimal of R with the fewest digits, the closest to v among those, ties to the
 * even one. With k = floor(log10 of R's width), R scaled by 10^-k is 1 to 10 long, so it holds
 * at most one multiple of 10 (the answer if there is one) and one of s = floor(v 10^-k), s + 1
 * (the closer of those in R otherwise). The scaled ends are computed as 4 x 2^q 10^-k from a
 * 126-bit over-estimate of 10^-k (pow10_table.c), rounded to odd: the integer part, its last
 * bit set if the 64 bits after the point are not all zero. That value compares with an even
 * integer as the exact real does (the Schubfach argument, R. Giulietti: the over-estimate adds
 * less than 2^-67, and no scaled end is a non-integer within 2^-64 of an integer).
 */
#include <stdint.h>
#include <string.h>

#define TVLQG_J_KMIN (-324)
#define TVLQG_J_ROWS 617
#define TVLQG_J_MAX_DIMS 32
#define TVLQG_J_NUMBER_MAX 24 /* "-1.2345678901234567e-308" */
#define TVLQG_J_SLACK 32 /* bytes a number may overwrite past its text, rounded up */

extern const uint64_t tvlqg_pow10_g[TVLQG_J_ROWS][2];

long tvlqg_k_json_bound(long ndim, const long *shape);
long tvlqg_k_json_array(long ndim, const long *shape, const double *x, char *out, long cap);
long tvlqg_k_json_number(double x, char *out);

/* floor((x m - b) / 2^s) for the exponents of doubles (tools/pow10_table.py checks them). */
static long tvlqg_j_floor_lin(long x, long m, long b, int s)
{
    long p = x * m - b;
    return p >= 0 ? p / (1L << s) : -((-p + (1L << s) - 1) / (1L << s));
}

#if defined(__SIZEOF_INT128__) && !defined(TVLQG_J_PORTABLE)
__extension__ typedef unsigned __int128 tvlqg_j_u128;
/* The 128-bit product a b as hi:lo. */
static void tvlqg_j_mul(uint64_t a, uint64_t b, uint64_t *hi, uint64_t *lo)
{
    const tvlqg_j_u128 p = (tvlqg_j_u128)a * b;
    *hi = (uint64_t)(p >> 64);
    *lo = (uint64_t)p;
}
#else
static void tvlqg_j_mul(uint64_t a, uint64_t b, uint64_t *hi, uint64_t *lo)
{
    const uint64_t a0 = a & 0xffffffffu, a1 = a >> 32, b0 = b & 0xffffffffu, b1 = b >> 32;
    const uint64_t p00 = a0 * b0, p01 = a0 * b1, p10 = a1 * b0, p11 = a1 * b1;
    const uint64_t mid = (p00 >> 32) + (p01 & 0xffffffffu) + (p10 & 0xffffffffu);
    *lo = (mid << 32) | (p00 & 0xffffffffu);
    *hi = p11 + (p01 >> 32) + (p10 >> 32) + (mid >> 32);
}
#endif

/* floor(g cp / 2^128), its last bit set if the next 64 bits are not all zero (round to odd). */
static uint64_t tvlqg_j_round_odd(const uint64_t *g, uint64_t cp)
{
    uint64_t x_hi, x_lo, y_hi, y_lo, mid;
    tvlqg_j_mul(g[1], cp, &x_hi, &x_lo);
    tvlqg_j_mul(g[0], cp, &y_hi, &y_lo);
    mid = y_lo + x_hi;
    y_hi += mid < y_lo;
    return y_hi | (mid != 0);
}

/* The shortest decimal f 10^e of the rounding interval of c 2^q (c > 0), as the file doc. */
static uint64_t tvlqg_j_shortest(uint64_t c, long q, long *e)
{
    const int boundary = c == ((uint64_t)1 << 52) && q > -1074;
    const uint64_t out = c & 1u, cb = c << 2, cbr = cb + 2, cbl = boundary ? cb - 1 : cb - 2;
    const long k = boundary ? tvlqg_j_floor_lin(q, 1262611L, 524031L, 22)
                            : tvlqg_j_floor_lin(q, 1262611L, 0L, 22);
    const int h = (int)(q + tvlqg_j_floor_lin(-k, 1741647L, 0L, 19) + 3);
    const uint64_t *g = tvlqg_pow10_g[k - TVLQG_J_KMIN];
    const uint64_t vb = tvlqg_j_round_odd(g, cb << h);
    const uint64_t vbl = tvlqg_j_round_odd(g, cbl << h);
    const uint64_t vbr = tvlqg_j_round_odd(g, cbr << h);
    const uint64_t s = vb >> 2, mid = (s << 2) + 2, s10 = s / 10;
    /* s 10^k, (s + 1) 10^k, 10 s10 10^k, 10 (s10 + 1) 10^k in R (the ends iff c is even) */
    const int s_in = vbl + out <= s << 2, t_in = mid + 2 + out <= vbr;
    const int s10_in = vbl + out <= s10 * 40, t10_in = (s10 + 1) * 40 + out <= vbr;
    const int shorter = s10_in ^ t10_in; /* the one multiple of 10 in R: fewer digits */
    const int closer_t = (vb > mid) | ((vb == mid) & (int)(s & 1u)); /* ties to even */
    uint64_t f = shorter ? s10 + (uint64_t)t10_in : s + (uint64_t)(t_in & ((s_in ^ 1) | closer_t));
    *e = k + shorter;
    while (f % 10 == 0) { /* only a multiple of 10 can end in zeros */
        f /= 10;
        *e += 1;
    }
    return f;
}

static const uint64_t tvlqg_j_pow10[18] = {
    1u, 10u, 100u, 1000u, 10000u, 100000u, 1000000u, 10000000u, 100000000u, 1000000000u,
    10000000000u, 100000000000u, 1000000000000u, 10000000000000u, 100000000000000u,
    1000000000000000u, 10000000000000000u, 100000000000000000u};

/* The number of decimal digits of 0 < f < 10^17. */
static long tvlqg_j_length(uint64_t f)
{
#if defined(__GNUC__)
    const long t = ((64 - __builtin_clzll(f)) * 1233) >> 12; /* floor(bits log10 2) */
    return t + (f >= tvlqg_j_pow10[t]);
#else
    long n = 1;
    while (n < 17 && f >= tvlqg_j_pow10[n]) {
        n++;
    }
    return n;
#endif
}

/* The 8 decimal digits of x < 10^8 in ASCII, the first in the low byte: x split in two halves
 * of 4 digits, each into two of 2, each into two of 1, the lanes of one 64-bit word at once
 * (floor(y 10486 / 2^20) = floor(y / 100) for y < 10^4, floor(y 103 / 2^10) = floor(y / 10)
 * for y < 100). */
static uint64_t tvlqg_j_ascii8(uint32_t x)
{
    uint64_t v = (uint64_t)(x / 10000u) | ((uint64_t)(x % 10000u) << 32);
    uint64_t c = ((v * 10486u) >> 20) & 0x0000007f0000007fu;
    v = c | ((v - c * 100u) << 16);
    c = ((v * 103u) >> 10) & 0x000f000f000f000fu;
    v = c | ((v - c * 10u) << 8);
    return v | 0x3030303030303030u;
}

/* The 8 bytes of w at p, the low byte first. */
static void tvlqg_j_put8(char *p, uint64_t w)
{
    unsigned char b[8];
    int i;
    for (i = 0; i < 8; i++) {
        b[i] = (unsigned char)(w >> (8 * i));
    }
    memcpy(p, b, 8);
}

/* repr(x) of a finite x at p; returns the end. The text is at most TVLQG_J_NUMBER_MAX bytes;
 * up to 16 bytes past its end may be overwritten. The digits are kept as the 17 bytes of
 * u0, u1, u2 (trailing zeros after the n significant ones) and written by 8-byte stores. */
static char *tvlqg_j_number(double x, char *p)
{
    uint64_t bits, frac, f, r, w1, w2, u0, u1, u2, s0, s1;
    long biased, e, n, point;
    memcpy(&bits, &x, sizeof bits);
    *p = '-';
    p += bits >> 63;
    frac = bits & (((uint64_t)1 << 52) - 1);
    biased = (long)((bits >> 52) & 0x7ffu);
    if (biased == 0 && frac == 0) {
        memcpy(p, "0.0", 3);
        return p + 3;
    }
    f = biased ? tvlqg_j_shortest(frac | ((uint64_t)1 << 52), biased - 1075, &e)
               : tvlqg_j_shortest(frac, -1074, &e);
    n = tvlqg_j_length(f);
    f *= tvlqg_j_pow10[17 - n]; /* 17 digits */
    r = f % 10000000000000000u;
    w1 = tvlqg_j_ascii8((uint32_t)(r / 100000000u));
    w2 = tvlqg_j_ascii8((uint32_t)(r % 100000000u));
    u0 = (uint64_t)('0' + f / 10000000000000000u) | (w1 << 8);
    u1 = (w1 >> 56) | (w2 << 8);
    u2 = w2 >> 56;
    point = e + n; /* value = 0.d1d2...dn 10^point */
    if (point > -4 && point <= 16) { /* repr's fixed notation */
        if (point <= 0) {
            memcpy(p, "0.000", 5);
            p += 2 - point;
            tvlqg_j_put8(p, u0);
            tvlqg_j_put8(p + 8, u1);
            p[16] = (char)u2;
            return p + n;
        }
        tvlqg_j_put8(p, u0);
        tvlqg_j_put8(p + 8, u1);
        p[16] = (char)u2;
        if (point < n) { /* the digits from d_(point+1) on, moved one byte on */
            const int sh = (int)(8 * (point & 7));
            if (point < 8) {
                s0 = (u0 >> sh) | (u1 << (64 - sh));
                s1 = (u1 >> sh) | (u2 << (64 - sh));
            } else if (point == 8) {
                s0 = u1;
                s1 = u2;
            } else if (point < 16) {
                s0 = (u1 >> sh) | (u2 << (64 - sh));
                s1 = u2 >> sh;
            } else {
                s0 = u2;
                s1 = 0;
            }
            p[point] = '.';
            tvlqg_j_put8(p + point + 1, s0);
            tvlqg_j_put8(p + point + 9, s1);
            return p + n + 1;
        }
        memcpy(p + n, "0000000000000000", 16);
        p += point;
        memcpy(p, ".0", 2);
        return p + 2;
    }
    p[0] = (char)u0;
    p[1] = '.';
    tvlqg_j_put8(p + 2, (u0 >> 8) | (u1 << 56));
    tvlqg_j_put8(p + 10, (u1 >> 8) | (u2 << 56));
    p += n > 1 ? n + 1 : 1;
    *p++ = 'e';
    point -= 1;
    if (point < 0) {
        *p++ = '-';
        point = -point;
    } else {
        *p++ = '+';
    }
    if (point >= 100) {
        *p++ = (char)('0' + point / 100);
        point %= 100;
    }
    *p++ = (char)('0' + point / 10);
    *p++ = (char)('0' + point % 10);
    return p;
}

long tvlqg_k_json_number(double x, char *out)
{
    uint64_t bits;
    memcpy(&bits, &x, sizeof bits);
    if (((bits >> 52) & 0x7ffu) == 0x7ffu) {
        return -1;
    }
    return (long)(tvlqg_j_number(x, out) - out);
}

/* The bytes tvlqg_k_json_array may write for this shape: TVLQG_J_NUMBER_MAX a number and two
 * for each bracket pair and separator, and TVLQG_J_SLACK; -1 for a bad shape or a size past
 * 2^40. */
long tvlqg_k_json_bound(long ndim, const long *shape)
{
    long i, lists = 1, extra = 0;
    if (ndim < 1 || ndim > TVLQG_J_MAX_DIMS) {
        return -1;
    }
    for (i = 0; i < ndim; i++) {
        if (shape[i] < 1 || shape[i] > (1L << 40) / lists) {
            return -1;
        }
        lists *= shape[i];
        extra += 2 * lists;
    }
    return TVLQG_J_NUMBER_MAX * lists + extra + TVLQG_J_SLACK;
}

/* The nested lists of the C-contiguous array x of shape[0..ndim) at out (cap bytes, at least
 * tvlqg_k_json_bound): the length written, or -1 (a bad shape, cap too small, or a number
 * not finite). */
long tvlqg_k_json_array(long ndim, const long *shape, const double *x, char *out, long cap)
{
    long idx[TVLQG_J_MAX_DIMS];
    const long bound = tvlqg_k_json_bound(ndim, shape);
    const long last = ndim - 1;
    char *p = out;
    long j;
    if (bound < 0 || cap < bound) {
        return -1;
    }
    for (j = 0; j < ndim; j++) {
        idx[j] = 0;
        *p++ = '[';
    }
    for (;;) {
        uint64_t bits;
        memcpy(&bits, x, sizeof bits);
        if (((bits >> 52) & 0x7ffu) == 0x7ffu) {
            return -1;
        }
        p = tvlqg_j_number(*x++, p);
        j = last;
        while (++idx[j] == shape[j]) {
            *p++ = ']';
            if (j == 0) {
                return (long)(p - out);
            }
            idx[j--] = 0;
        }
        *p++ = ',';
        *p++ = ' ';
        for (; j < last; j++) {
            *p++ = '[';
        }
    }
}
