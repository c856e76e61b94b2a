/*
 * mn_qmul.h - private: 16 x 16 -> 32 products for the fixed-point modules (odometry_q.c, posctl_q.c).
 *
 * On the AVR (MUL, MULS, MULSU: the ATmega2560 and ATmega32 have them) written out as in Atmel's
 * AVR201 (four 8 x 8 products, signed partial products sign-extended from the carry MULS/MULSU
 * leave): ~20 cycles where avr-gcc calls __mulhisi3 / __usmulhisi3 / __umulhisi3 (~35-45 with the
 * call), and avr-gcc never falls back to its 32 x 32 routine for them. Checked against the C
 * products on random and extreme operands in simavr (docs/derivations/odometry_q.md and
 * posctl_q.md). Elsewhere the plain C products.
 * r0 and r1 are avr-gcc's temporary and zero registers: r1 is cleared again at the end.
 */
#ifndef MECANAV_MN_QMUL_H
#define MECANAV_MN_QMUL_H

#include <stdint.h>

/* Inlined always (-Os would otherwise call them: the call costs what the product does). */
#if defined(__GNUC__)
#define MN__QMUL_INLINE inline __attribute__((always_inline))
#else
#define MN__QMUL_INLINE inline
#endif

#if defined(__AVR__) && defined(__AVR_HAVE_MUL__)
static MN__QMUL_INLINE int32_t mn__mul_ss(int16_t a, int16_t b)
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
static MN__QMUL_INLINE int32_t mn__mul_us(uint16_t a, int16_t b)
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

static MN__QMUL_INLINE uint32_t mn__mul_uu(uint16_t a, uint16_t b)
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
static MN__QMUL_INLINE int32_t mn__mul_ss(int16_t a, int16_t b)
{
    return (int32_t)a * b;
}

static MN__QMUL_INLINE int32_t mn__mul_us(uint16_t a, int16_t b)
{
    return (int32_t)a * b;
}

static MN__QMUL_INLINE uint32_t mn__mul_uu(uint16_t a, uint16_t b)
{
    return (uint32_t)a * b;
}
#endif

#endif /* MECANAV_MN_QMUL_H */
