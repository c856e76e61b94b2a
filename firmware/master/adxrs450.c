/* firmware/master/adxrs450.c - ADXRS450 frame building and checking (see adxrs450.h). */
#include "adxrs450.h"

static uint8_t parity8(uint8_t b)
{
    b ^= (uint8_t)(b >> 4);
    b ^= (uint8_t)(b >> 2);
    b ^= (uint8_t)(b >> 1);
    return (uint8_t)(b & 1u);
}

bool adx_odd_parity32(uint32_t w)
{
    uint8_t x = (uint8_t)(w ^ (w >> 8) ^ (w >> 16) ^ (w >> 24));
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
    *status_bits = (uint8_t)(frame & 0xFEu);
    uint16_t hi = (uint16_t)(frame >> 16);
    if (!adx_odd_parity32(frame) || parity8((uint8_t)(hi ^ (hi >> 8))) != 1u) {
        return ADX_ERR_PARITY;
    }
    if (((frame >> 26) & 3u) != 1u) {
        return ADX_ERR_STATUS;
    }
    if (frame & ADX_FAULT_MASK) {
        return ADX_ERR_FAULT;
    }
    *rate_lsb = (int16_t)(uint16_t)(frame >> 10);
    return ADX_OK;
}

int32_t adx_lsb_to_q16radps(int16_t lsb)
{
    /* 14.29794 = 14 + 19526 / 65536 (pi / 180 / 80 * 65536 = 14.297938...) */
    const int32_t frac = (int32_t)lsb * 19526;
    return (int32_t)lsb * 14 + (frac >= 0 ? (frac + 32768) >> 16 : -((-frac + 32768) >> 16));
}
