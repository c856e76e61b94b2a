/*
 * mn_fixed.h - private: the integer primitives of the fixed-point twins (pid_q.c, odometry_q.c,
 * posctl_q.c, fixed.c; formats in mecanav/fixed.h). One home and one name per behaviour: every
 * name that drops bits says how (_floor: towards -infinity, _round: to nearest with ties
 * upwards, _trunc: towards zero, _sat: saturated). Include only from core/src.
 *
 * Shifts of negative values and signed conversions go through unsigned arithmetic (defined
 * behaviour in C; on the AVR byte and word moves instead of shift loops: avr-gcc -Os shifts a
 * 32-bit value by n in an n-round loop, but takes a word of it with a register move).
 *
 * 16 x 16 -> 32 products (mn__mul_ss, mn__mul_us, mn__mul_uu): on the AVR (MUL, MULS, MULSU:
 * the ATmega2560 and ATmega32 have them) written out as in Atmel's AVR201 (four 8 x 8 products,
 * signed partial products sign-extended from the carry MULS/MULSU leave): ~20 cycles where
 * avr-gcc calls __mulhisi3 / __usmulhisi3 / __umulhisi3 (~35-45 with the call), and avr-gcc
 * never falls back to its 32 x 32 routine for them. Checked against the C products on random and
 * extreme operands in simavr (docs/derivations/odometry_q.md and posctl_q.md). Elsewhere the
 * plain C products. r0 and r1 are avr-gcc's temporary and zero registers: r1 is cleared again at
 * the end.
 */
#ifndef MECANAV_MN_FIXED_H
#define MECANAV_MN_FIXED_H

#include <stdint.h>
#include <string.h>

#include "mn_math.h"

/* ---- 16 x 16 -> 32 products (exact) --------------------------------------------------------- */

#if defined(__AVR__) && defined(__AVR_HAVE_MUL__)
static MN__INLINE int32_t mn__mul_ss(int16_t a, int16_t b)
{
    int32_t r;
    uint8_t z;
    __asm__("clr %1\n\t"
            "muls %B2, %B3\n\t"
            "movw %C0, r0\n\t"
            "mul %A2, %A3\n\t"
            "movw %A0, r0\n\t"
            "mulsu %B2, %A3\n\t"
            "sbc %D0, %1\n\t"
            "add %B0, r0\n\t"
            "adc %C0, r1\n\t"
            "adc %D0, %1\n\t"
            "mulsu %B3, %A2\n\t"
            "sbc %D0, %1\n\t"
            "add %B0, r0\n\t"
            "adc %C0, r1\n\t"
            "adc %D0, %1\n\t"
            "clr __zero_reg__"
            : "=&r"(r), "=&r"(z)
            : "a"(a), "a"(b));
    return r;
}

/* a unsigned, b signed */
static MN__INLINE int32_t mn__mul_us(uint16_t a, int16_t b)
{
    int32_t r;
    uint8_t z;
    __asm__("clr %1\n\t"
            "mulsu %B3, %B2\n\t"
            "movw %C0, r0\n\t"
            "mul %A2, %A3\n\t"
            "movw %A0, r0\n\t"
            "mul %B2, %A3\n\t"
            "add %B0, r0\n\t"
            "adc %C0, r1\n\t"
            "adc %D0, %1\n\t"
            "mulsu %B3, %A2\n\t"
            "sbc %D0, %1\n\t"
            "add %B0, r0\n\t"
            "adc %C0, r1\n\t"
            "adc %D0, %1\n\t"
            "clr __zero_reg__"
            : "=&r"(r), "=&r"(z)
            : "a"(a), "a"(b));
    return r;
}

static MN__INLINE uint32_t mn__mul_uu(uint16_t a, uint16_t b)
{
    uint32_t r;
    uint8_t z;
    __asm__("clr %1\n\t"
            "mul %B2, %B3\n\t"
            "movw %C0, r0\n\t"
            "mul %A2, %A3\n\t"
            "movw %A0, r0\n\t"
            "mul %B2, %A3\n\t"
            "add %B0, r0\n\t"
            "adc %C0, r1\n\t"
            "adc %D0, %1\n\t"
            "mul %A2, %B3\n\t"
            "add %B0, r0\n\t"
            "adc %C0, r1\n\t"
            "adc %D0, %1\n\t"
            "clr __zero_reg__"
            : "=&r"(r), "=&r"(z)
            : "r"(a), "r"(b));
    return r;
}
#else
static MN__INLINE int32_t mn__mul_ss(int16_t a, int16_t b)
{
    return (int32_t)a * b;
}

static MN__INLINE int32_t mn__mul_us(uint16_t a, int16_t b)
{
    return (int32_t)a * b;
}

static MN__INLINE uint32_t mn__mul_uu(uint16_t a, uint16_t b)
{
    return (uint32_t)a * b;
}
#endif

/* ---- halves, reinterpretation, absolute value, saturation ------------------------------------ */

#if defined(__BYTE_ORDER__) && (__BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__)
#error "mn_fixed.h splits 32-bit words as little-endian (AVR, ARM, x86)"
#endif

/* The two 16-bit halves of a word. Through a union avr-gcc keeps them as 16-bit register pairs
 * (measured with `make ctl-cycles`: the position controller's step takes 35-80 cycles more when
 * the halves are taken with shifts by 16). */
typedef union {
    uint32_t u;
    int32_t s;
    struct {
        uint16_t lo;
        uint16_t hi;
    } h;
    struct {
        uint16_t lo;
        int16_t hi;
    } sh;
} mn__split32_t;

/* The int32 whose two's-complement bits are u (no implementation-defined conversion). */
static MN__INLINE int32_t mn__s32_from_bits(uint32_t u)
{
    int32_t r;
    memcpy(&r, &u, sizeof r);
    return r;
}

/* The int16 whose two's-complement bits are u. */
static MN__INLINE int16_t mn__s16_from_bits(uint16_t u)
{
    int16_t r;
    memcpy(&r, &u, sizeof r);
    return r;
}

/* floor(v 2^-16) as int16 (every int32 v): the high half. A 16-bit value to avr-gcc: its
 * products with it are 16 x 16 -> 32, not 32 x 32. */
static MN__INLINE int16_t mn__hi16_floor(int32_t v)
{
    mn__split32_t w;
    w.s = v;
    return w.sh.hi;
}

/* round(v 2^-16), ties upwards, as int16 (v + 2^15 must not overflow): the high half of v + 2^15. */
static MN__INLINE int16_t mn__hi16_round(int32_t v)
{
    return mn__hi16_floor(v + INT32_C(32768));
}

/* floor(v 2^-16) of an unsigned value: its high half. */
static MN__INLINE uint16_t mn__hi16u_floor(uint32_t v)
{
    mn__split32_t w;
    w.u = v;
    return w.h.hi;
}

/* v as int16 for v in int16 range: the low half, reinterpreted. */
static MN__INLINE int16_t mn__lo16(int32_t v)
{
    return mn__s16_from_bits((uint16_t)(uint32_t)v);
}

/* floor(v 2^-16) as int32 for the two's-complement value v whose bits are u (byte moves on the
 * AVR: the bias 2^31 makes the shift an unsigned one). */
static MN__INLINE int32_t mn__shr16_floor_bits(uint32_t u)
{
    return (int32_t)((u + UINT32_C(0x80000000)) >> 16) - INT32_C(32768);
}

/* floor(v 2^-16) as int32, any int32 v. */
static MN__INLINE int32_t mn__shr16_floor(int32_t v)
{
    return mn__shr16_floor_bits((uint32_t)v);
}

/* floor(v 2^-n) as int16 for 0 < n < 16 and a result in int16: the high half shifted up 16 - n,
 * the low half's top 16 - n bits below it (16-bit shifts only). */
static MN__INLINE int16_t mn__shr_to16_floor(int32_t v, uint8_t n)
{
    mn__split32_t w;
    w.s = v;
    return mn__s16_from_bits((uint16_t)((uint16_t)(w.h.hi << (16u - n)) | (uint16_t)(w.h.lo >> n)));
}

/* round(v 2^-n), ties upwards, saturated to [-lim, lim] (0 < n < 16, lim < 2^15 - 1): v + 2^(n-1)
 * clamped first so that the shifted value fits int16 (|v + 2^(n-1)| < 2^31). */
static MN__INLINE int16_t mn__shr_to16_round_sat(int32_t v, uint8_t n, int16_t lim)
{
    const int32_t lo = -(int32_t)lim * (INT32_C(1) << n), hi = (int32_t)lim * (INT32_C(1) << n);
    int32_t t = v + (INT32_C(1) << (n - 1u));
    t = t < lo ? lo : (t > hi ? hi : t);
    return mn__shr_to16_floor(t, n);
}

/* v / 2^k, truncated towards zero (0 <= k < 32; no implementation-defined signed shift). */
static MN__INLINE int32_t mn__shr_trunc(int32_t v, uint8_t k)
{
    return v >= 0 ? (int32_t)((uint32_t)v >> k) : -(int32_t)((uint32_t)(-v) >> k);
}

/* |v| as uint32 (INT32_MIN included). */
static MN__INLINE uint32_t mn__uabs32(int32_t v)
{
    return v < 0 ? (uint32_t)0 - (uint32_t)v : (uint32_t)v;
}

/* v saturated to the symmetric int16 range [-32767, 32767]. */
static MN__INLINE int16_t mn__sat16(int32_t v)
{
    return (int16_t)(v > 32767 ? 32767 : (v < -32767 ? -32767 : v));
}

/* ---- products that drop bits ----------------------------------------------------------------- */

/* round(a b 2^-16), ties upwards, for a = hi 2^16 + lo given as its halves and an int16 b: two
 * 16 x 16 products, the low one's >> 16 a word move. */
static MN__INLINE int32_t mn__mul_halves_shr16_round(int16_t hi, uint16_t lo, int16_t b)
{
    /* |lo b + 2^15| < 2^31 and its rounded high half fits int16: no 32-bit shift */
    return mn__mul_ss(hi, b) + mn__hi16_round(mn__mul_us(lo, b));
}

/* round(a b 2^-16), ties upwards, for any int32 a and int16 b. */
static MN__INLINE int32_t mn__mul_shr16_round(int32_t a, int16_t b)
{
    return mn__mul_halves_shr16_round(mn__hi16_floor(a), (uint16_t)(uint32_t)a, b);
}

/* round(a b 2^-14) for b in Q14 (|b| <= 2^14) and |a| < 2^29. */
static MN__INLINE int32_t mn__mul_q14_round(int32_t a, int16_t b)
{
    return mn__mul_shr16_round(a * 4, b);
}

/* round(a b 2^-15) for b in Q15 and |a| < 2^30. */
static MN__INLINE int32_t mn__mul_q15_round(int32_t a, int16_t b)
{
    return mn__mul_shr16_round(a * 2, b);
}

/* ---- float -> integer at configuration time ------------------------------------------------- */

/* (Not forced inline: float code, called at init, set_config, set_path.) */

/* x rounded to the nearest integer, ties away from zero, as mn_real_t (then saturated or
 * converted by the caller). */
static inline mn_real_t mn__round_real(mn_real_t x)
{
    return x >= 0 ? x + MN_R(0.5) : x - MN_R(0.5);
}

/* x rounded to the nearest int32, ties away from zero, for |x| < 2^31 - 1. */
static inline int32_t mn__round_i32(mn_real_t x)
{
    return (int32_t)(x < 0 ? x - MN_R(0.5) : x + MN_R(0.5));
}

#endif /* MECANAV_MN_FIXED_H */
