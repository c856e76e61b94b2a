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

adx_result_t adx_parse(uint32_t frame, mn_real_t *rate_radps, uint8_t *status_bits)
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
    int16_t lsb = (int16_t)(uint16_t)(frame >> 10);
    /* deg/s -> rad/s: pi / 180 / 80 per LSB */
    *rate_radps = (mn_real_t)lsb * (mn_real_t)(3.14159265358979323846 / 180.0 / ADX_LSB_PER_DPS);
    return ADX_OK;
}
