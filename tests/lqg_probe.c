/* Probe of a generated scheduled LQG controller (tests/test_lqg_guards.py): the measurements of a
 * real control loop against its C, one line "ok <name>" per check that held (the first that
 * fails prints "FAIL <name> line <n>" and exits 1). The test writes it with pfx_ / PFX_ replaced
 * by the prefix; it includes pfx_data.c itself so that it can copy the static tables into RAM
 * and corrupt the copy. Readings: y = 0.1 on every row (a plant at rest near its set point). */
#include <stdio.h>
#include <string.h>

#include "pfx.h"
#include "pfx_data.c"

#if PFX_SCALAR_IS_DOUBLE
typedef double T;
typedef uint64_t BITS;
typedef tvlqg_lqg_tables_f64 TABLES;
#define EXP_FIRST 52U
#define EXP_BITS 11U
#define FINITE(v) tvlqg_lqg_finite_f64(v)
#define HUGE_VALUE 1.7976931348623157e308
#else
typedef float T;
typedef uint32_t BITS;
typedef tvlqg_lqg_tables_f32 TABLES;
#define EXP_FIRST 23U
#define EXP_BITS 8U
#define FINITE(v) tvlqg_lqg_finite_f32(v)
#define HUGE_VALUE 3.40282347e38f
#endif

#define CHECK(name, c)                                              \
    do {                                                            \
        if (!(c)) {                                                 \
            printf("FAIL %s line %d\n", name, __LINE__);            \
            return 1;                                               \
        }                                                           \
    } while (0)

static pfx_lqg s; /* static, as in firmware: an out-of-bounds write is a global overflow */

static T flip_bit(T v, unsigned bit)
{
    BITS w;
    memcpy(&w, &v, sizeof w);
    w ^= (BITS)((BITS)1U << bit);
    memcpy(&v, &w, sizeof v);
    return v;
}

static T nan_value(void)
{
    volatile T big = HUGE_VALUE;
    return (big * big) - (big * big);
}

static void readings(T *y, T value)
{
    unsigned i;
    for (i = 0U; i < PFX_ROWS; ++i) {
        y[i] = value;
    }
}

static int all_finite(const T *u)
{
    unsigned i;
    for (i = 0U; i < PFX_M; ++i) {
        if (!FINITE(u[i])) {
            return 0;
        }
    }
    return 1;
}

/* the first row of the lowest sensor of mask */
static unsigned row_of(uint32_t mask)
{
    unsigned j = 0U;
    while (((mask >> j) & 1U) == 0U) {
        ++j;
    }
    return pfx_tables.sensor_row[j];
}

/* init, then `steps` normal steps; 0 if one was not OK */
static int run_normal(unsigned steps)
{
    T y[PFX_ROWS], u[PFX_M];
    unsigned k;
    readings(y, (T)0.1);
    for (k = 0U; k < steps; ++k) {
        if (pfx_step(&s, y, pfx_sensors_next(&s), u) != TVLQG_OK || !all_finite(u)) {
            return 0;
        }
    }
    return 1;
}

int main(void)
{
    T y[PFX_ROWS], u[PFX_M];
    unsigned bit, wild = 0U;
    uint32_t next;
    tvlqg_status st;

    /* the mask bit macros */
    CHECK("sensor_macros", (PFX_SENSOR_WIRED | PFX_SENSOR_RADIO) == ((1UL << PFX_SENSORS) - 1UL));
    printf("ok sensor_macros\n");

    /* one wild reading (every exponent bit of 0.1 flipped in turn, and NaN, +-Inf, +-max)
       at k = 5, then 40 normal readings: OK within one step, u finite throughout */
    for (bit = EXP_FIRST; bit < EXP_FIRST + EXP_BITS + 5U; ++bit) {
        T v;
        if (bit < EXP_FIRST + EXP_BITS) {
            v = flip_bit((T)0.1, bit);
        } else if (bit == EXP_FIRST + EXP_BITS) {
            v = nan_value();
        } else if (bit == EXP_FIRST + EXP_BITS + 1U) {
            v = (T)HUGE_VALUE * (T)2; /* +Inf */
        } else if (bit == EXP_FIRST + EXP_BITS + 2U) {
            v = -(T)HUGE_VALUE * (T)2;
        } else if (bit == EXP_FIRST + EXP_BITS + 3U) {
            v = (T)HUGE_VALUE;
        } else {
            v = -(T)HUGE_VALUE;
        }
        CHECK("wild_init", pfx_init(&s) == TVLQG_OK);
        CHECK("wild_before", run_normal(5U));
        readings(y, (T)0.1);
        next = pfx_sensors_next(&s);
        CHECK("wild_scheduled", next != 0U);
        y[row_of(next)] = v;
        st = pfx_step(&s, y, next, u);
        CHECK("wild_step_ok", st == TVLQG_OK);
        CHECK("wild_u_finite", all_finite(u));
        if ((s.info & TVLQG_LQG_INFO_RESET) != 0U) {
            ++wild;
        }
        readings(y, (T)0.1);
        st = pfx_step(&s, y, pfx_sensors_next(&s), u);
        CHECK("wild_next_ok", st == TVLQG_OK && all_finite(u));
        CHECK("wild_next_normal", (s.info & (TVLQG_LQG_INFO_RESET | TVLQG_LQG_INFO_FALLBACK)) == 0U);
        CHECK("wild_after", run_normal(39U));
        CHECK("wild_k", pfx_step_index(&s) == 5U + 1U + 1U + 39U);
    }
    printf("ok wild_readings %u\n", wild);

    /* the reading: 0.1 with the top bit of its exponent flipped */
    CHECK("flip_init", pfx_init(&s) == TVLQG_OK);
    CHECK("flip_before", run_normal(3U));
    readings(y, (T)0.1);
    next = pfx_sensors_next(&s);
    y[row_of(next)] = flip_bit((T)0.1, EXP_FIRST + EXP_BITS - 1U);
    CHECK("flip_step", pfx_step(&s, y, next, u) == TVLQG_OK && all_finite(u));
    CHECK("flip_reset", (s.info & TVLQG_LQG_INFO_RESET) != 0U);
    CHECK("flip_after", run_normal(40U));
    printf("ok flipped_exponent %.9g\n", (double)flip_bit((T)0.1, EXP_FIRST + EXP_BITS - 1U));

    /* a NaN reading at k = 3: OK, counted as missing, k advances; an error at k = 3: the
       fallback, k advances too */
    CHECK("nan_init", pfx_init(&s) == TVLQG_OK);
    CHECK("nan_before", run_normal(3U));
    CHECK("nan_k3", pfx_step_index(&s) == 3U);
    readings(y, (T)0.1);
    next = pfx_sensors_next(&s);
    y[row_of(next)] = nan_value();
    CHECK("nan_step", pfx_step(&s, y, next, u) == TVLQG_OK && all_finite(u));
    CHECK("nan_info", (s.info & (TVLQG_LQG_INFO_NONFINITE | TVLQG_LQG_INFO_MISSED))
                      == (TVLQG_LQG_INFO_NONFINITE | TVLQG_LQG_INFO_MISSED));
    CHECK("nan_k4", pfx_step_index(&s) == 4U);
    CHECK("err_init", pfx_init(&s) == TVLQG_OK);
    CHECK("err_before", run_normal(3U));
    readings(y, (T)0.1);
    st = pfx_step(&s, y, 1UL << PFX_SENSORS, u); /* a sensor that does not exist */
    CHECK("err_status", st == TVLQG_ERR_MASK);
    CHECK("err_u", u[0] == (T)0 && s.info == TVLQG_LQG_INFO_FALLBACK);
    CHECK("err_k4", pfx_step_index(&s) == 4U);
#if PFX_D > 0
    CHECK("err_ring", s.u_hist[((s.core.head + PFX_D - 1U) % PFX_D) * PFX_M] == (T)0);
#endif
    CHECK("err_after", run_normal(10U));
    printf("ok nan_at_k3\n");

    /* init_with refuses a huge or NaN u_past (and x0), and the instance stays refused */
    {
        T up[PFX_D * PFX_M + 1U], x0[PFX_N];
        memset(up, 0, sizeof up);
        memset(x0, 0, sizeof x0);
        up[0] = (T)HUGE_VALUE;
        CHECK("huge_u_past", pfx_init_with(&s, NULL, up) == TVLQG_ERR_RANGE);
        CHECK("refused_step", pfx_step(&s, y, 1U, u) == TVLQG_ERR_NOT_INITIALIZED && u[0] == (T)0);
        up[0] = nan_value();
        CHECK("nan_u_past", pfx_init_with(&s, NULL, up) == TVLQG_ERR_NONFINITE_ARG);
        x0[0] = nan_value();
        CHECK("nan_x0", pfx_init_with(&s, x0, NULL) == TVLQG_ERR_NONFINITE_ARG);
        x0[0] = (T)HUGE_VALUE;
        CHECK("huge_x0", pfx_init_with(&s, x0, NULL) == TVLQG_ERR_RANGE);
        up[0] = (T)0.5;
        x0[0] = (T)0.25;
        CHECK("good_start", pfx_init_with(&s, x0, up) == TVLQG_OK && s.xhat[0] == (T)0.25);
        CHECK("good_after", run_normal(5U));
    }
    printf("ok init_with\n");

    /* a corrupted ring head: refused (no out-of-bounds write), u zeros, nothing changes */
    CHECK("head_init", pfx_init(&s) == TVLQG_OK);
    CHECK("head_before", run_normal(2U));
    {
        static pfx_lqg copy;
        const uint32_t heads[3] = {PFX_D, 1000U, 0xFFFFFFFFUL};
        unsigned c;
        for (c = 0U; c < 3U; ++c) {
            s.core.head = heads[c];
            memcpy(&copy, &s, sizeof s);
            u[0] = (T)7;
            CHECK("head_status", pfx_step(&s, y, pfx_sensors_next(&s), u) == TVLQG_ERR_CORRUPT);
            CHECK("head_u", u[0] == (T)0);
            CHECK("head_unchanged", memcmp(&copy, &s, sizeof s) == 0);
        }
    }
    printf("ok corrupted_head\n");

    /* a never initialised instance (RAM garbage): refused */
    memset(&s, 0xA5, sizeof s);
    u[0] = (T)7;
    CHECK("uninit_step", pfx_step(&s, y, 1U, u) == TVLQG_ERR_NOT_INITIALIZED && u[0] == (T)0);
    CHECK("uninit_next", pfx_sensors_next(&s) == 0U && pfx_step_index(&s) == 0U);
    s.core.magic = TVLQG_LQG_MAGIC;
    CHECK("uninit_magic", pfx_step(&s, y, 1U, u) == TVLQG_ERR_CORRUPT);
    printf("ok uninitialised\n");

    /* the ROM self-test: the tables pass; a RAM copy with one bit of Kx flipped, or one size
       changed, or a table missing, does not */
    CHECK("crc_check", pfx_tables_check() == TVLQG_OK);
    CHECK("crc_value", pfx_tables_crc32(&pfx_tables) == PFX_TABLES_CRC32);
    {
        static T kx[sizeof pfx_tab_Kx / sizeof pfx_tab_Kx[0]];
        TABLES t = pfx_tables;
        memcpy(kx, pfx_tab_Kx, sizeof kx);
        t.Kx = kx;
        CHECK("copy_crc", pfx_tables_crc32(&t) == PFX_TABLES_CRC32);
        kx[sizeof kx / sizeof kx[0] / 2U] = flip_bit(kx[sizeof kx / sizeof kx[0] / 2U], 3U);
        CHECK("copy_flip", pfx_tables_crc32(&t) != PFX_TABLES_CRC32);
        memcpy(kx, pfx_tab_Kx, sizeof kx);
        t.n += 1U;
        CHECK("copy_size", pfx_tables_crc32(&t) != PFX_TABLES_CRC32);
        t = pfx_tables;
        t.x0 = NULL;
        CHECK("copy_null", pfx_tables_crc32(&t) == (PFX_TABLES_CRC32 ^ 0xFFFFFFFFUL));
    }
    printf("ok tables_crc %08lx\n", (unsigned long)PFX_TABLES_CRC32);
    return 0;
}
