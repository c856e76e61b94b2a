/*
 * mn_bits.h - private: cheap IEEE-754 checks on mn_real_t by its bit pattern.
 *
 * On the AVR every float comparison or subtraction is a soft-float library call (~40-130 cycles);
 * looking at the exponent bits costs a few integer instructions. Used by the fast loops
 * (PID step) for finite checks and "same dt as last time" tests. Include only from core/src.
 */
#ifndef MECANAV_MN_BITS_H
#define MECANAV_MN_BITS_H

#include <stdint.h>
#include <string.h>
#include "mecanav/mn_types.h"

#if MN_REAL_IS_FLOAT
typedef uint32_t mn_real_bits_t;
#define MN_BITS_EXP_MASK ((mn_real_bits_t)0x7F800000UL)
#define MN_BITS_SIGN ((mn_real_bits_t)0x80000000UL)
#else
typedef uint64_t mn_real_bits_t;
#define MN_BITS_EXP_MASK ((mn_real_bits_t)0x7FF0000000000000ULL)
#define MN_BITS_SIGN ((mn_real_bits_t)0x8000000000000000ULL)
#endif

static inline mn_real_bits_t mn_bits(mn_real_t x)
{
    mn_real_bits_t b;
    memcpy(&b, &x, sizeof b);
    return b;
}

/* Neither NaN nor infinite: the exponent field is not all ones. */
static inline int mn_bits_finite(mn_real_bits_t b) { return (b & MN_BITS_EXP_MASK) != MN_BITS_EXP_MASK; }

/* Sign bit set (true for -0.0 too). */
static inline int mn_bits_negative(mn_real_bits_t b) { return (b & MN_BITS_SIGN) != 0; }

/* Exactly +0.0 or -0.0. */
static inline int mn_bits_zero(mn_real_bits_t b) { return (b & ~MN_BITS_SIGN) == 0; }

#endif /* MECANAV_MN_BITS_H */
