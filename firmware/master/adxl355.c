/* firmware/master/adxl355.c - ADXL355 frames and checks (see adxl355.h). */
#include "adxl355.h"

uint8_t adxl_cmd(uint8_t reg, bool read)
{
    return (uint8_t)((uint8_t)(reg << 1) | (read ? 1u : 0u));
}

adxl_result_t adxl_check_id(const uint8_t id[3])
{
    return (id[0] == ADXL_ID_AD && id[1] == ADXL_ID_MST && id[2] == ADXL_ID_PART) ? ADXL_OK : ADXL_ERR_ID;
}

int32_t adxl_axis(const uint8_t b[3])
{
    /* 20 bits: b[0] bits 19..12, b[1] bits 11..4, b[2] bits 7..4 = bits 3..0 */
    uint32_t u = ((uint32_t)b[0] << 12) | ((uint32_t)b[1] << 4) | ((uint32_t)b[2] >> 4);
    if (u & 0x80000UL) {
        return (int32_t)u - (int32_t)0x100000L;
    }
    return (int32_t)u;
}

adxl_result_t adxl_parse(uint8_t status, const uint8_t data[ADXL_SAMPLE_BYTES], int32_t raw[2])
{
    if (status & ADXL_STATUS_NVM_BUSY) {
        return ADXL_ERR_BUSY;
    }
    if (!(status & ADXL_STATUS_DATA_RDY)) {
        return ADXL_ERR_NOT_READY;
    }
    raw[0] = adxl_axis(&data[0]);
    raw[1] = adxl_axis(&data[3]);
    for (int k = 0; k < 2; k++) {
        if (raw[k] >= 524287L || raw[k] <= -524288L) {
            return ADXL_ERR_SATURATED;
        }
    }
    return ADXL_OK;
}

float adxl_raw_to_mps2(int32_t raw)
{
    return (float)raw * (9.80665f / 256000.0f);
}
