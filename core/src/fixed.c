/* fixed.c - fixed-point formats of the 8-bit position loop (mecanav/fixed.h). */
#include "mecanav/fixed.h"

#include "mn_math.h"
#include "mn_qmul.h"

/* sin(pi/2 x) for x in [0, 1] (Q15, 0..32768) in Q14: odd polynomial
 * x (A - x^2 (B - x^2 (C - x^2 D))), least-squares fit with max error 5.9e-7 before quantisation
 * (docs/derivations/fixed.md); A in Q16 (> 1), B, C, D in Q16. Unsigned throughout: every
 * bracket is positive on [0, 1]. */
#define SIN_A_Q16 UINT32_C(102943) /* 1.5707910 */
#define SIN_B_Q16 UINT16_C(42329)  /* 0.6458929 */
#define SIN_C_Q16 UINT16_C(5206)   /* 0.0794344 */
#define SIN_D_Q16 UINT16_C(284)    /* 0.0043331 */

/* v >> 15 for v < 2^31, without the bit-by-bit shift loop avr-gcc emits for a 32-bit shift by
 * 15 (~100 cycles): the high half moved up one bit and the top bit of the low half. Same value. */
static inline uint16_t shr15(uint32_t v)
{
    return (uint16_t)((uint16_t)((uint16_t)(v >> 16) << 1) | (uint16_t)((uint16_t)v >> 15));
}

static int16_t sin_quarter_q14(uint16_t x_q15)
{
    const uint16_t x2 = shr15(mn__mul_uu(x_q15, x_q15) + (1u << 14));
    uint16_t t = (uint16_t)(SIN_C_Q16 - shr15(mn__mul_uu(x2, SIN_D_Q16) + (1u << 14)));
    t = (uint16_t)(SIN_B_Q16 - shr15(mn__mul_uu(x2, t) + (1u << 14)));
    /* a = A - y (< 2^17) and the result round(x a / 2^17) = floor((floor(x a / 2) + 2^15) / 2^16),
     * floor(x a / 2) = x (a >> 1) + (a odd ? x >> 1 : 0); with A = 2 51471 + 1: a >> 1 =
     * 51471 - (y >> 1), a odd <=> y even. All 16-bit operands: the AVR's 16 x 16 multiply and a
     * final shift by 16 (a register move) instead of a 32 x 32 multiply and a 17-step shift loop. */
    const uint16_t y = shr15(mn__mul_uu(x2, t) + (1u << 14));
    const uint16_t a2 = (uint16_t)((SIN_A_Q16 >> 1) - (y >> 1));
    uint32_t h = mn__mul_uu(x_q15, a2);
    if (!(y & 1u)) {
        h += (uint16_t)(x_q15 >> 1);
    }
    return (int16_t)((h + (UINT32_C(1) << 15)) >> 16);
}

void mn_q_sincos(uint32_t theta_bam, int16_t *cos_q14, int16_t *sin_q14)
{
    /* quadrant from the top two bits, position in the quarter as Q15 (rounded) */
    /* (compares on the top byte: avr-gcc -Os shifts a 32-bit value right by 30 in a 30-step loop,
     * ~220 cycles, and folds bit tests back into that shift) */
    const uint8_t top = (uint8_t)(theta_bam >> 24);
    const uint8_t quad = top >= 0xC0u ? 3u : (top >= 0x80u ? 2u : (top >= 0x40u ? 1u : 0u));
    /* bits 29..14 of the angle (theta << 2, high half), rounded to 15 bits: 0..32768 */
    const uint16_t x = (uint16_t)(((uint32_t)(uint16_t)((theta_bam << 2) >> 16) + 1u) >> 1);
    const int16_t s = sin_quarter_q14(x);
    const int16_t c = sin_quarter_q14((uint16_t)(32768u - x));
    switch (quad) {
    case 0:
        *cos_q14 = c;
        *sin_q14 = s;
        break;
    case 1:
        *cos_q14 = (int16_t)-s;
        *sin_q14 = c;
        break;
    case 2:
        *cos_q14 = (int16_t)-c;
        *sin_q14 = (int16_t)-s;
        break;
    default:
        *cos_q14 = s;
        *sin_q14 = (int16_t)-c;
        break;
    }
}

mn_real_t mn_q_to_real(int32_t v, uint8_t frac_bits)
{
    mn_real_t f = (mn_real_t)v;
    if (v == 0 || frac_bits == 0) {
        return f;
    }
#if MN_REAL_IS_FLOAT
    uint32_t b;
    memcpy(&b, &f, sizeof b);
    /* |v| >= 1: exponent >= 127 > frac_bits, no underflow. (<< 7 on 16 bits, then a word move:
     * avr-gcc -Os loops a 32-bit << 23 bit by bit, ~160 cycles) */
    b -= (uint32_t)(uint16_t)((uint16_t)frac_bits << 7) << 16;
#else
    uint64_t b;
    memcpy(&b, &f, sizeof b);
    b -= (uint64_t)frac_bits << 52;
#endif
    memcpy(&f, &b, sizeof f);
    return f;
}

uint32_t mn_q_bam_from_rad(mn_real_t theta_rad)
{
    if (!mn_is_finite(theta_rad)) {
        return 0;
    }
    /* turns in [0, 1), then 2^32 of them; double on the host, float (24 bits) on the AVR */
    mn_real_t t = theta_rad / (2 * MN_PI);
    t -= (mn_real_t)floor((double)t);
    mn_real_t b = t * MN_R(4294967296.0);
    if (!(b < MN_R(4294967296.0))) {
        return 0; /* t rounded up to 1: one whole turn */
    }
    return (uint32_t)b;
}

mn_real_t mn_q_rad_from_bam(uint32_t theta_bam)
{
    const int32_t s = theta_bam <= (uint32_t)INT32_MAX ? (int32_t)theta_bam : -(int32_t)(~theta_bam) - 1;
    return (mn_real_t)s * (MN_PI / MN_R(2147483648.0));
}

mn_status_t mn_qpose_from_pose(const mn_pose2d_t *p, mn_qpose_t *q)
{
    if (p == NULL || q == NULL) {
        return MN_ERR_NULL;
    }
    if (!mn_is_finite(p->x_m) || !mn_is_finite(p->y_m) || !mn_is_finite(p->theta_rad)) {
        return MN_ERR_NONFINITE;
    }
    if (!(mn_fabs(p->x_m) < MN_R(32767.0)) || !(mn_fabs(p->y_m) < MN_R(32767.0))) {
        return MN_ERR_RANGE;
    }
    mn_qpose_t r;
    const mn_real_t xs = p->x_m * MN_R(65536.0), ys = p->y_m * MN_R(65536.0);
    r.x_q16m = (int32_t)(xs < 0 ? xs - MN_R(0.5) : xs + MN_R(0.5));
    r.y_q16m = (int32_t)(ys < 0 ? ys - MN_R(0.5) : ys + MN_R(0.5));
    r.theta_bam = mn_q_bam_from_rad(p->theta_rad);
    mn_q_sincos(r.theta_bam, &r.cos_q14, &r.sin_q14);
    *q = r;
    return MN_OK;
}

mn_status_t mn_qpose_to_pose(const mn_qpose_t *q, mn_pose2d_t *p)
{
    if (p == NULL || q == NULL) {
        return MN_ERR_NULL;
    }
    p->x_m = mn_q_to_real(q->x_q16m, 16);
    p->y_m = mn_q_to_real(q->y_q16m, 16);
    p->theta_rad = mn_q_rad_from_bam(q->theta_bam);
    return MN_OK;
}
