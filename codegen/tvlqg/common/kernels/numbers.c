/* Exact decimal text of doubles for the JSON outputs (tvlqg.common.strict_json): Grisu2
 * (Loitsch, "Printing floating-point numbers quickly and accurately with integers", PLDI 2010;
 * the layout of the digit loop follows Milo Yip's dtoa-benchmark), whose digits always read back
 * as the same double (they lie strictly inside its rounding interval) and are the shortest such
 * digits for all but about 0.1% of doubles; the text is laid out as Python's repr lays out its
 * digits (positional for decimal exponents -4..15, else d.ddde+XX), so a number is valid JSON.
 * C99 and libc only; the caller owns the output buffer.
 */
#include <stdint.h>
#include <string.h>

long tvlqg_k_json_array(const double *x, long ndim, const long *shape, char *out, long cap);
long tvlqg_k_number(double v, char *out);

typedef struct {
    uint64_t f;
    int e;
} tvlqg_diyfp;

/* 10^(-348 + 8 i), i = 0..86: the 64-bit significand rounded to nearest and its binary exponent
 * (generated with exact rational arithmetic) */
static const struct {
    uint64_t f;
    int e;
} cached[87] = {
    {0xfa8fd5a0081c0288ULL, -1220},
    {0xbaaee17fa23ebf76ULL, -1193},
    {0x8b16fb203055ac76ULL, -1166},
    {0xcf42894a5dce35eaULL, -1140},
    {0x9a6bb0aa55653b2dULL, -1113},
    {0xe61acf033d1a45dfULL, -1087},
    {0xab70fe17c79ac6caULL, -1060},
    {0xff77b1fcbebcdc4fULL, -1034},
    {0xbe5691ef416bd60cULL, -1007},
    {0x8dd01fad907ffc3cULL, -980},
    {0xd3515c2831559a83ULL, -954},
    {0x9d71ac8fada6c9b5ULL, -927},
    {0xea9c227723ee8bcbULL, -901},
    {0xaecc49914078536dULL, -874},
    {0x823c12795db6ce57ULL, -847},
    {0xc21094364dfb5637ULL, -821},
    {0x9096ea6f3848984fULL, -794},
    {0xd77485cb25823ac7ULL, -768},
    {0xa086cfcd97bf97f4ULL, -741},
    {0xef340a98172aace5ULL, -715},
    {0xb23867fb2a35b28eULL, -688},
    {0x84c8d4dfd2c63f3bULL, -661},
    {0xc5dd44271ad3cdbaULL, -635},
    {0x936b9fcebb25c996ULL, -608},
    {0xdbac6c247d62a584ULL, -582},
    {0xa3ab66580d5fdaf6ULL, -555},
    {0xf3e2f893dec3f126ULL, -529},
    {0xb5b5ada8aaff80b8ULL, -502},
    {0x87625f056c7c4a8bULL, -475},
    {0xc9bcff6034c13053ULL, -449},
    {0x964e858c91ba2655ULL, -422},
    {0xdff9772470297ebdULL, -396},
    {0xa6dfbd9fb8e5b88fULL, -369},
    {0xf8a95fcf88747d94ULL, -343},
    {0xb94470938fa89bcfULL, -316},
    {0x8a08f0f8bf0f156bULL, -289},
    {0xcdb02555653131b6ULL, -263},
    {0x993fe2c6d07b7facULL, -236},
    {0xe45c10c42a2b3b06ULL, -210},
    {0xaa242499697392d3ULL, -183},
    {0xfd87b5f28300ca0eULL, -157},
    {0xbce5086492111aebULL, -130},
    {0x8cbccc096f5088ccULL, -103},
    {0xd1b71758e219652cULL, -77},
    {0x9c40000000000000ULL, -50},
    {0xe8d4a51000000000ULL, -24},
    {0xad78ebc5ac620000ULL, 3},
    {0x813f3978f8940984ULL, 30},
    {0xc097ce7bc90715b3ULL, 56},
    {0x8f7e32ce7bea5c70ULL, 83},
    {0xd5d238a4abe98068ULL, 109},
    {0x9f4f2726179a2245ULL, 136},
    {0xed63a231d4c4fb27ULL, 162},
    {0xb0de65388cc8ada8ULL, 189},
    {0x83c7088e1aab65dbULL, 216},
    {0xc45d1df942711d9aULL, 242},
    {0x924d692ca61be758ULL, 269},
    {0xda01ee641a708deaULL, 295},
    {0xa26da3999aef774aULL, 322},
    {0xf209787bb47d6b85ULL, 348},
    {0xb454e4a179dd1877ULL, 375},
    {0x865b86925b9bc5c2ULL, 402},
    {0xc83553c5c8965d3dULL, 428},
    {0x952ab45cfa97a0b3ULL, 455},
    {0xde469fbd99a05fe3ULL, 481},
    {0xa59bc234db398c25ULL, 508},
    {0xf6c69a72a3989f5cULL, 534},
    {0xb7dcbf5354e9beceULL, 561},
    {0x88fcf317f22241e2ULL, 588},
    {0xcc20ce9bd35c78a5ULL, 614},
    {0x98165af37b2153dfULL, 641},
    {0xe2a0b5dc971f303aULL, 667},
    {0xa8d9d1535ce3b396ULL, 694},
    {0xfb9b7cd9a4a7443cULL, 720},
    {0xbb764c4ca7a44410ULL, 747},
    {0x8bab8eefb6409c1aULL, 774},
    {0xd01fef10a657842cULL, 800},
    {0x9b10a4e5e9913129ULL, 827},
    {0xe7109bfba19c0c9dULL, 853},
    {0xac2820d9623bf429ULL, 880},
    {0x80444b5e7aa7cf85ULL, 907},
    {0xbf21e44003acdd2dULL, 933},
    {0x8e679c2f5e44ff8fULL, 960},
    {0xd433179d9c8cb841ULL, 986},
    {0x9e19db92b4e31ba9ULL, 1013},
    {0xeb96bf6ebadf77d9ULL, 1039},
    {0xaf87023b9bf0ee6bULL, 1066}
};

static const uint64_t pow10u[20] = {
    1ULL, 10ULL, 100ULL, 1000ULL, 10000ULL, 100000ULL, 1000000ULL, 10000000ULL, 100000000ULL,
    1000000000ULL, 10000000000ULL, 100000000000ULL, 1000000000000ULL, 10000000000000ULL,
    100000000000000ULL, 1000000000000000ULL, 10000000000000000ULL, 100000000000000000ULL,
    1000000000000000000ULL, 10000000000000000000ULL};

static tvlqg_diyfp mul(tvlqg_diyfp x, tvlqg_diyfp y)
{
    const uint64_t m32 = 0xFFFFFFFFULL;
    const uint64_t a = x.f >> 32, b = x.f & m32, c = y.f >> 32, d = y.f & m32;
    const uint64_t ac = a * c, bc = b * c, ad = a * d, bd = b * d;
    uint64_t tmp = (bd >> 32) + (ad & m32) + (bc & m32);
    tvlqg_diyfp r;
    tmp += 1ULL << 31; /* round */
    r.f = ac + (ad >> 32) + (bc >> 32) + (tmp >> 32);
    r.e = x.e + y.e + 64;
    return r;
}

static tvlqg_diyfp normalize(tvlqg_diyfp x)
{
    while (!(x.f & 0x8000000000000000ULL)) {
        x.f <<= 1;
        x.e--;
    }
    return x;
}

static int count_digits(uint32_t n)
{
    int k = 1;
    while (k < 10 && n >= (uint32_t)pow10u[k]) {
        k++;
    }
    return k;
}

static void grisu_round(char *buf, int len, uint64_t delta, uint64_t rest, uint64_t ten_kappa,
                        uint64_t wp_w)
{
    while (rest < wp_w && delta - rest >= ten_kappa
           && (rest + ten_kappa < wp_w || wp_w - rest > rest + ten_kappa - wp_w)) {
        buf[len - 1]--;
        rest += ten_kappa;
    }
}

/* digits of a positive finite v into buf (at most 17), *k: v ~ digits x 10^k */
static int grisu2(double v, char *buf, int *k)
{
    const uint64_t hidden = 1ULL << 52;
    uint64_t bits, f;
    int be, e, kk, kappa, len = 0;
    double dk;
    unsigned index;
    tvlqg_diyfp w, wp, wm, c, W, Wp, Wm, one;
    uint64_t delta, wp_w, p2;
    uint32_t p1;
    memcpy(&bits, &v, sizeof bits);
    be = (int)((bits >> 52) & 0x7FF);
    f = bits & (hidden - 1);
    if (be) {
        f += hidden;
        e = be - 1075;
    } else {
        e = -1074;
    }
    w.f = f;
    w.e = e;
    /* boundaries m+ and m- of the rounding interval */
    wp.f = (f << 1) + 1;
    wp.e = e - 1;
    while (!(wp.f & (hidden << 1))) {
        wp.f <<= 1;
        wp.e--;
    }
    wp.f <<= 10;
    wp.e -= 10;
    if (f == hidden) {
        wm.f = (f << 2) - 1;
        wm.e = e - 2;
    } else {
        wm.f = (f << 1) - 1;
        wm.e = e - 1;
    }
    wm.f <<= wm.e - wp.e;
    wm.e = wp.e;
    /* the cached power that brings wp's exponent to -60..-32 */
    dk = (double)(-61 - wp.e) * 0.30102999566398114 + 347.0;
    kk = (int)dk;
    if (dk - (double)kk > 0.0) {
        kk++;
    }
    index = (unsigned)((kk >> 3) + 1);
    *k = -(-348 + (int)index * 8);
    c.f = cached[index].f;
    c.e = cached[index].e;
    W = mul(normalize(w), c);
    Wp = mul(wp, c);
    Wm = mul(wm, c);
    Wm.f++;
    Wp.f--;
    delta = Wp.f - Wm.f;
    wp_w = Wp.f - W.f;
    one.f = 1ULL << -Wp.e;
    one.e = Wp.e;
    p1 = (uint32_t)(Wp.f >> -one.e);
    p2 = Wp.f & (one.f - 1);
    kappa = count_digits(p1);
    while (kappa > 0) {
        uint32_t d;
        uint64_t tmp;
        switch (kappa) { /* constant divisors: multiplications, not divisions */
        case 10:
            d = p1 / 1000000000u;
            p1 %= 1000000000u;
            break;
        case 9:
            d = p1 / 100000000u;
            p1 %= 100000000u;
            break;
        case 8:
            d = p1 / 10000000u;
            p1 %= 10000000u;
            break;
        case 7:
            d = p1 / 1000000u;
            p1 %= 1000000u;
            break;
        case 6:
            d = p1 / 100000u;
            p1 %= 100000u;
            break;
        case 5:
            d = p1 / 10000u;
            p1 %= 10000u;
            break;
        case 4:
            d = p1 / 1000u;
            p1 %= 1000u;
            break;
        case 3:
            d = p1 / 100u;
            p1 %= 100u;
            break;
        case 2:
            d = p1 / 10u;
            p1 %= 10u;
            break;
        default:
            d = p1;
            p1 = 0;
            break;
        }
        if (d || len) {
            buf[len++] = (char)('0' + d);
        }
        kappa--;
        tmp = ((uint64_t)p1 << -one.e) + p2;
        if (tmp <= delta) {
            *k += kappa;
            grisu_round(buf, len, delta, tmp, pow10u[kappa] << -one.e, wp_w);
            return len;
        }
    }
    for (;;) {
        char d;
        p2 *= 10;
        delta *= 10;
        d = (char)(p2 >> -one.e);
        if (d || len) {
            buf[len++] = (char)('0' + d);
        }
        p2 &= one.f - 1;
        kappa--;
        if (p2 < delta) {
            const int idx = -kappa;
            *k += kappa;
            grisu_round(buf, len, delta, p2, one.f, wp_w * (idx < 20 ? pow10u[idx] : 0));
            return len;
        }
    }
}

/* The text of a finite v as Python's repr lays out its digits; returns its length (<= 24). */
long tvlqg_k_number(double v, char *out)
{
    char digits[20];
    char *p = out;
    int len, k, x, i;
    if (v < 0.0 || (v == 0.0 && 1.0 / v < 0.0)) {
        *p++ = '-';
        v = -v;
    }
    if (v == 0.0) {
        memcpy(p, "0.0", 3);
        return (long)(p + 3 - out);
    }
    len = grisu2(v, digits, &k);
    x = len + k - 1; /* decimal exponent: v = d.ddd x 10^x */
    if (x >= -5 + 1 && x < 16) {
        const int point = len + k; /* digits before the point */
        if (point <= 0) {
            *p++ = '0';
            *p++ = '.';
            for (i = 0; i < -point; i++) {
                *p++ = '0';
            }
            memcpy(p, digits, (size_t)len);
            p += len;
        } else if (point >= len) {
            memcpy(p, digits, (size_t)len);
            p += len;
            for (i = len; i < point; i++) {
                *p++ = '0';
            }
            *p++ = '.';
            *p++ = '0';
        } else {
            memcpy(p, digits, (size_t)point);
            p += point;
            *p++ = '.';
            memcpy(p, digits + point, (size_t)(len - point));
            p += len - point;
        }
    } else {
        int ax = x < 0 ? -x : x;
        *p++ = digits[0];
        if (len > 1) {
            *p++ = '.';
            memcpy(p, digits + 1, (size_t)(len - 1));
            p += len - 1;
        }
        *p++ = 'e';
        *p++ = x < 0 ? '-' : '+';
        if (ax >= 100) {
            *p++ = (char)('0' + ax / 100);
            ax %= 100;
            *p++ = (char)('0' + ax / 10);
        } else {
            *p++ = (char)('0' + ax / 10);
        }
        *p++ = (char)('0' + ax % 10);
    }
    return (long)(p - out);
}

/* The nested JSON lists of x (C order, ndim >= 1 axes of the given sizes, every entry finite),
 * ", " between items as Python's json writes them. Returns the length, or -1 if cap is short. */
long tvlqg_k_json_array(const double *x, long ndim, const long *shape, char *out, long cap)
{
    long idx[32];
    long size = 1, i, pos = 0, depth;
    if (ndim < 1 || ndim > 32) {
        return -1;
    }
    for (i = 0; i < ndim; i++) {
        size *= shape[i];
        idx[i] = 0;
    }
    if (size <= 0) {
        return -1;
    }
    for (i = 0; i < ndim; i++) {
        out[pos++] = '[';
    }
    for (i = 0; i < size; i++) {
        if (cap - pos < 32 + 2 * ndim) {
            return -1;
        }
        pos += tvlqg_k_number(x[i], out + pos);
        /* close the axes that end here, then open the next item's */
        depth = ndim - 1;
        while (depth >= 0 && ++idx[depth] == shape[depth]) {
            idx[depth] = 0;
            out[pos++] = ']';
            depth--;
        }
        if (depth < 0) {
            break;
        }
        out[pos++] = ',';
        out[pos++] = ' ';
        for (depth = depth + 1; depth < ndim; depth++) {
            out[pos++] = '[';
        }
    }
    return pos;
}
