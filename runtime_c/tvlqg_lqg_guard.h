/**
 * @file tvlqg_lqg_guard.h
 * @brief The guards of the scheduled LQG runtime (tvlqg_lqg.h) and of the code generated for
 *        it: builds that would delete the runtime's NaN/Inf checks are refused, finiteness is
 *        read from the IEEE-754 exponent bits (never from a comparison a compiler may fold), and
 *        the CRC-32 of the ROM self-test (<prefix>_tables_check).
 *
 * CRC-32: the IEEE 802.3 polynomial, reflected (0xEDB88320), initial value and final XOR
 * 0xFFFFFFFF: the CRC of zlib.crc32 and of PNG. tvlqg_lqg_crc32_begin(), then the _u8/_u16/_u32/
 * _f32/_f64 updates over arrays, then tvlqg_lqg_crc32_end(). Every element is fed least
 * significant byte first (an IEEE-754 scalar as the integer of its bits), so the value is that of
 * the little-endian image of the tables whatever the target's byte order. Bitwise (8 shifts per
 * byte, no lookup table): no data in flash, a few milliseconds for 30 kB on a Cortex-M4.
 */
#ifndef TVLQG_LQG_GUARD_H
#define TVLQG_LQG_GUARD_H

#include <stddef.h>
#include <stdint.h>
#include <string.h>

/* -ffast-math, -ffinite-math-only and -Ofast let the compiler assume that no value is NaN or
   infinite, so every check of the runtime that a reading, an estimate or an input is finite
   could be deleted: such a build could output NaN with status OK. Refused. */
#if defined(__FAST_MATH__)
#error "tvlqg_lqg: do not build with -ffast-math or -Ofast (they delete the NaN/Inf checks)"
#endif
#if defined(__FINITE_MATH_ONLY__) && __FINITE_MATH_ONLY__
#error "tvlqg_lqg: do not build with -ffinite-math-only (it deletes the NaN/Inf checks)"
#endif

#ifdef __cplusplus
extern "C" {
#endif

/* IEEE-754 binary32 and binary64 scalars are assumed (and checked here at compile time). */
typedef char tvlqg_lqg_float_is_32_bits[(sizeof(float) == 4U) ? 1 : -1];
typedef char tvlqg_lqg_double_is_64_bits[(sizeof(double) == 8U) ? 1 : -1];

/** @brief 1 if v is neither NaN nor infinite (its exponent bits are not all ones), else 0. */
static inline int tvlqg_lqg_finite_f32(float v)
{
    uint32_t w;
    (void)memcpy(&w, &v, sizeof w);
    return (w & 0x7F800000UL) != 0x7F800000UL;
}

/** @brief Double build of tvlqg_lqg_finite_f32. */
static inline int tvlqg_lqg_finite_f64(double v)
{
    uint64_t w;
    (void)memcpy(&w, &v, sizeof w);
    return (w & 0x7FF0000000000000ULL) != 0x7FF0000000000000ULL;
}

/** @brief The CRC register before the first byte. */
static inline uint32_t tvlqg_lqg_crc32_begin(void)
{
    return 0xFFFFFFFFUL;
}

/** @brief The CRC-32 value of the bytes fed so far. */
static inline uint32_t tvlqg_lqg_crc32_end(uint32_t crc)
{
    return crc ^ 0xFFFFFFFFUL;
}

/** @brief Feed the low `bytes` bytes of `value`, least significant first. */
static inline uint32_t tvlqg_lqg_crc32_word(uint32_t crc, uint64_t value, uint32_t bytes)
{
    uint32_t i, b;
    for (i = 0U; i < bytes; ++i) {
        crc ^= (uint32_t)((value >> (8U * i)) & 0xFFU);
        for (b = 0U; b < 8U; ++b) {
            crc = ((crc & 1U) != 0U) ? ((crc >> 1) ^ 0xEDB88320UL) : (crc >> 1);
        }
    }
    return crc;
}

static inline uint32_t tvlqg_lqg_crc32_u8(uint32_t crc, const uint8_t *v, size_t count)
{
    size_t i;
    for (i = 0U; i < count; ++i) {
        crc = tvlqg_lqg_crc32_word(crc, v[i], 1U);
    }
    return crc;
}

static inline uint32_t tvlqg_lqg_crc32_u16(uint32_t crc, const uint16_t *v, size_t count)
{
    size_t i;
    for (i = 0U; i < count; ++i) {
        crc = tvlqg_lqg_crc32_word(crc, v[i], 2U);
    }
    return crc;
}

static inline uint32_t tvlqg_lqg_crc32_u32(uint32_t crc, const uint32_t *v, size_t count)
{
    size_t i;
    for (i = 0U; i < count; ++i) {
        crc = tvlqg_lqg_crc32_word(crc, v[i], 4U);
    }
    return crc;
}

static inline uint32_t tvlqg_lqg_crc32_f32(uint32_t crc, const float *v, size_t count)
{
    size_t i;
    for (i = 0U; i < count; ++i) {
        uint32_t w;
        (void)memcpy(&w, &v[i], sizeof w);
        crc = tvlqg_lqg_crc32_word(crc, w, 4U);
    }
    return crc;
}

static inline uint32_t tvlqg_lqg_crc32_f64(uint32_t crc, const double *v, size_t count)
{
    size_t i;
    for (i = 0U; i < count; ++i) {
        uint64_t w;
        (void)memcpy(&w, &v[i], sizeof w);
        crc = tvlqg_lqg_crc32_word(crc, w, 8U);
    }
    return crc;
}

#ifdef __cplusplus
}
#endif

#endif /* TVLQG_LQG_GUARD_H */
