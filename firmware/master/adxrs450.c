/* firmware/master/adxrs450.c - ADXRS450 frame building and checking (see adxrs450.h). */
#include "adxrs450.h"

static uint8_t parity8(uint8_t b)
{
    b ^= (uint8_t)(b >> 4);
    b ^= (uint8_t)(b >> 2);
    b ^= (uint8_t)(b >> 1);
    return (uint8_t)(b & 1u);
}

/* On the bytes: avr-gcc compiles 32-bit shifts by constants that are not multiples of 8 as bit
 * loops, so every field below is taken from a byte. */
static uint8_t byte_of(uint32_t w, uint8_t k)
{
    return (uint8_t)(w >> (8u * k));
}

bool adx_odd_parity32(uint32_t w)
{
    uint8_t x = (uint8_t)(byte_of(w, 0) ^ byte_of(w, 1) ^ byte_of(w, 2) ^ byte_of(w, 3));
    return parity8(x) == 1u;
}

uint32_t adx_command(bool chk)
{
    uint32_t w = 0x20000000UL | (chk ? 0x2UL : 0UL);
    if (!adx_odd_parity32(w)) {
        w |= 1UL;
    }
    return w;
}

adx_result_t adx_parse(uint32_t frame, int16_t *rate_lsb, uint8_t *status_bits)
{
    const uint8_t b0 = byte_of(frame, 0), b1 = byte_of(frame, 1), b2 = byte_of(frame, 2), b3 = byte_of(frame, 3);
    *status_bits = (uint8_t)(b0 & 0xFEu);
    /* P0 covers bits 31..16, P the whole frame: both odd */
    if (parity8((uint8_t)(b0 ^ b1 ^ b2 ^ b3)) != 1u || parity8((uint8_t)(b2 ^ b3)) != 1u) {
        return ADX_ERR_PARITY;
    }
    if (((b3 >> 2) & 3u) != 1u) { /* ST, bits 27..26 */
        return ADX_ERR_STATUS;
    }
    if (b0 & ADX_FAULT_MASK) {
        return ADX_ERR_FAULT;
    }
    /* rate data, bits 25..10: (frame >> 10) & 0xFFFF from bytes 3..1 */
    const uint16_t hi = (uint16_t)(((uint16_t)b3 << 8) | b2); /* bits 31..16 */
    *rate_lsb = (int16_t)(uint16_t)((uint16_t)(hi << 6) | (uint16_t)(b1 >> 2));
    return ADX_OK;
}

int32_t adx_lsb_to_q16radps(int16_t lsb)
{
    /* 2^16 pi / 180 / 80 = 14.2977372... = 14 + 19512.507 / 65536, rounded to 14 + 19513 / 65536 */
    const int32_t frac = (int32_t)lsb * 19513;
    return (int32_t)lsb * 14 + (frac >= 0 ? (frac + 32768) >> 16 : -((-frac + 32768) >> 16));
}
