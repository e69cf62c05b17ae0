/**
 * @file tvlqg_lqg_guard.h
 * @brief The guards of the scheduled LQG runtime (tvlqg_lqg.h) and of the code generated for
 *        it: builds that would delete the runtime's NaN/Inf checks are refused, and finiteness
 *        is read from the IEEE-754 exponent bits (never from a comparison a compiler may fold).
 *        The CRC-32 of the ROM self-test is tvlqg_lqg_crc32_f32/_f64 (tvlqg_lqg.h).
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

#ifdef __cplusplus
}
#endif

#endif /* TVLQG_LQG_GUARD_H */
