/*
 * mn_math.h - private: math wrappers that pick the float or double libm call for mn_real_t, and
 * the core's two inlining attributes. Not a public header (not bound to Python); include only
 * from core/src.
 */
#ifndef MECANAV_MN_MATH_H
#define MECANAV_MN_MATH_H

#include <math.h>
#include <stdint.h>
#include <string.h>
#include "mecanav/mn_types.h"

#if MN_REAL_IS_FLOAT
#define MN_R(x) (x##f)
static inline mn_real_t mn_sqrt(mn_real_t x) { return sqrtf(x); }
static inline mn_real_t mn_sin(mn_real_t x) { return sinf(x); }
static inline mn_real_t mn_cos(mn_real_t x) { return cosf(x); }
static inline mn_real_t mn_atan2(mn_real_t y, mn_real_t x) { return atan2f(y, x); }
static inline mn_real_t mn_fabs(mn_real_t x) { return fabsf(x); }
static inline mn_real_t mn_fmod(mn_real_t x, mn_real_t y) { return fmodf(x, y); }
#else
#define MN_R(x) (x)
static inline mn_real_t mn_sqrt(mn_real_t x) { return sqrt(x); }
static inline mn_real_t mn_sin(mn_real_t x) { return sin(x); }
static inline mn_real_t mn_cos(mn_real_t x) { return cos(x); }
static inline mn_real_t mn_atan2(mn_real_t y, mn_real_t x) { return atan2(y, x); }
static inline mn_real_t mn_fabs(mn_real_t x) { return fabs(x); }
static inline mn_real_t mn_fmod(mn_real_t x, mn_real_t y) { return fmod(x, y); }
#endif

#define MN_PI MN_R(3.14159265358979323846)

/* MN__INLINE: always inlined (avr-gcc -Os would call a small helper, and on the AVR the call,
 * with the registers it saves, costs more than the helper). MN__NOINLINE: kept out of line (its
 * frame stays out of the caller's: on the AVR a frame over 63 bytes makes every stack access
 * cost extra instructions). */
#if defined(__GNUC__)
#define MN__INLINE inline __attribute__((always_inline))
#define MN__NOINLINE __attribute__((noinline))
#else
#define MN__INLINE inline
#define MN__NOINLINE
#endif

/* True when x is neither NaN nor infinite: the IEEE-754 exponent field is not all ones. Looking
 * at the bits costs a few integer instructions; on the AVR the arithmetic test (x - x == x - x)
 * was a soft-float subtraction and two comparisons, ~300 cycles per call. */
static inline int mn_is_finite(mn_real_t x)
{
#if MN_REAL_IS_FLOAT
    uint32_t b;
    memcpy(&b, &x, sizeof b);
    return (b & UINT32_C(0x7F800000)) != UINT32_C(0x7F800000);
#else
    uint64_t b;
    memcpy(&b, &x, sizeof b);
    return (b & UINT64_C(0x7FF0000000000000)) != UINT64_C(0x7FF0000000000000);
#endif
}

/* Wrap an angle to [-pi, pi). */
static inline mn_real_t mn_wrap_angle(mn_real_t a)
{
    a = mn_fmod(a + MN_PI, 2 * MN_PI);
    if (a < 0) {
        a += 2 * MN_PI;
    }
    return a - MN_PI;
}

#endif /* MECANAV_MN_MATH_H */
