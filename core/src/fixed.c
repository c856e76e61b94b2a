/* fixed.c - fixed-point formats of the 8-bit position loop (mecanav/fixed.h). */
#include "mecanav/fixed.h"

#include "mn_fixed.h"
#include "mn_math.h"

/* sin(pi/2 k / 256) in Q15, k = 0..256, rounded (generated with Python's math.sin; the test
 * checks every angle's result against libm). In flash on the AVR (514 B, read with lpm). */
#if defined(__AVR__)
#include <avr/pgmspace.h>
#define SIN_TAB(i) pgm_read_word(&sin_q15[(i)])
static const uint16_t sin_q15[257] PROGMEM = {
#else
#define SIN_TAB(i) sin_q15[(i)]
static const uint16_t sin_q15[257] = {
#endif
    0, 201, 402, 603, 804, 1005, 1206, 1407, 1608, 1809, 2009, 2210,
    2411, 2611, 2811, 3012, 3212, 3412, 3612, 3812, 4011, 4211, 4410, 4609,
    4808, 5007, 5205, 5404, 5602, 5800, 5998, 6195, 6393, 6590, 6787, 6983,
    7180, 7376, 7571, 7767, 7962, 8157, 8351, 8546, 8740, 8933, 9127, 9319,
    9512, 9704, 9896, 10088, 10279, 10469, 10660, 10850, 11039, 11228, 11417, 11605,
    11793, 11980, 12167, 12354, 12540, 12725, 12910, 13095, 13279, 13463, 13646, 13828,
    14010, 14192, 14373, 14553, 14733, 14912, 15091, 15269, 15447, 15624, 15800, 15976,
    16151, 16326, 16500, 16673, 16846, 17018, 17190, 17361, 17531, 17700, 17869, 18037,
    18205, 18372, 18538, 18703, 18868, 19032, 19195, 19358, 19520, 19681, 19841, 20001,
    20160, 20318, 20475, 20632, 20788, 20943, 21097, 21251, 21403, 21555, 21706, 21856,
    22006, 22154, 22302, 22449, 22595, 22740, 22884, 23028, 23170, 23312, 23453, 23593,
    23732, 23870, 24008, 24144, 24279, 24414, 24548, 24680, 24812, 24943, 25073, 25202,
    25330, 25457, 25583, 25708, 25833, 25956, 26078, 26199, 26320, 26439, 26557, 26674,
    26791, 26906, 27020, 27133, 27246, 27357, 27467, 27576, 27684, 27791, 27897, 28002,
    28106, 28209, 28311, 28411, 28511, 28610, 28707, 28803, 28899, 28993, 29086, 29178,
    29269, 29359, 29448, 29535, 29622, 29707, 29792, 29875, 29957, 30038, 30118, 30196,
    30274, 30350, 30425, 30499, 30572, 30644, 30715, 30784, 30853, 30920, 30986, 31050,
    31114, 31177, 31238, 31298, 31357, 31415, 31471, 31527, 31581, 31634, 31686, 31737,
    31786, 31834, 31881, 31927, 31972, 32015, 32058, 32099, 32138, 32177, 32214, 32251,
    32286, 32319, 32352, 32383, 32413, 32442, 32470, 32496, 32522, 32546, 32568, 32590,
    32610, 32629, 32647, 32664, 32679, 32693, 32706, 32718, 32729, 32738, 32746, 32753,
    32758, 32762, 32766, 32767, 32768,
};

/* sin(pi/2 x) for x in [0, 1] (Q15, 0..32768) in Q14: linear interpolation in the table above
 * (docs/derivations/fixed.md: interpolation error <= (pi/512)^2 / 8 = 4.7e-6, table and
 * rounding below one Q14 LSB together). Every step is 8 or 16 bits wide: the table difference
 * (<= 202) times the 7-bit fraction is one 8 x 8 multiply, the divisions by 128 and 2 high
 * bytes and single shifts. */
static int16_t sin_quarter_q14(uint16_t x_q15)
{
    if (x_q15 >= 32768u) {
        return 16384;
    }
    const uint16_t x2 = (uint16_t)(x_q15 << 1);
    const uint8_t i = (uint8_t)(x2 >> 8);       /* x / 128: the high byte of 2 x */
    const uint8_t f = (uint8_t)(x_q15 & 0x7Fu); /* x mod 128 */
    const uint16_t t0 = SIN_TAB(i), t1 = SIN_TAB((uint16_t)i + 1u);
    const uint16_t p = (uint16_t)((uint8_t)(t1 - t0) * f) + 64u; /* (t1 - t0) f + 64 < 2^15 */
    const uint16_t v15 = (uint16_t)(t0 + (uint16_t)((uint16_t)(p << 1) >> 8)); /* t0 + p / 128 */
    return (int16_t)((v15 + 1u) >> 1);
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
    return (mn_real_t)mn__s32_from_bits(theta_bam) * (MN_PI / MN_R(2147483648.0));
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
    r.x_q16m = mn__round_i32(xs);
    r.y_q16m = mn__round_i32(ys);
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

#if MN_REAL_IS_FLOAT && defined(__BYTE_ORDER__) && (__BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__)
#error "mn_q_duty_q15 reads the float's bytes as little-endian (AVR, ARM, x86)"
#endif
int16_t mn_q_duty_q15(mn_real_t duty)
{
#if MN_REAL_IS_FLOAT
    uint8_t by[4]; /* little-endian bytes of the float (avr-gcc loops 32-bit shifts by 23 or 31) */
    memcpy(by, &duty, sizeof by);
    const uint8_t e = (uint8_t)((uint8_t)(by[3] << 1) | (by[2] >> 7)); /* biased exponent */
    if (e < 112u) {
        return 0; /* |duty| < 2^-15 (zero and subnormals included) */
    }
    int16_t v;
    if (e >= 127u) {
        if (e == 255u && ((by[2] & 0x7Fu) | by[1] | by[0]) != 0) {
            return 0; /* NaN */
        }
        v = 32767; /* |duty| >= 1, infinities included */
    } else {
        /* the mantissa's top 16 bits with the implicit one: |duty| 2^15 = m16 2^(e - 127) */
        const uint16_t m16 = (uint16_t)(((uint16_t)(by[2] | 0x80u) << 8) | by[1]);
        v = (int16_t)(m16 >> (uint8_t)(127u - e)); /* < 2^15 for e < 127 */
    }
    return (by[3] & 0x80u) ? (int16_t)-v : v;
#else
    if (duty != duty) {
        return 0;
    }
    const mn_real_t v = duty * MN_R(32768.0);
    return (int16_t)(v >= MN_R(32767.0) ? 32767 : (v <= MN_R(-32767.0) ? -32767 : (int32_t)v));
#endif
}
