/*
 * firmware/master/adxl355.h - ADXL355 3-axis accelerometer on the master's SPI, beside the
 * ADXRS450 (own chip select): frames and checks (portable C, no I/O).
 *
 * SPI (ADXL355 datasheet, "Serial communications"): mode 0, MSB first; the first byte is
 * (register address << 1) | R/W (1 = read), then the data bytes; a multi-byte read auto-increments
 * the address. Registers used:
 *   0x00 DEVID_AD = 0xAD, 0x01 DEVID_MST = 0x1D, 0x02 PARTID = 0xED (identity, checked at start-up)
 *   0x04 STATUS: bit 0 DATA_RDY, bit 2 FIFO_OVR, bit 4 NVM_BUSY
 *   0x08..0x10 XDATA3 XDATA2 XDATA1 YDATA3 .. ZDATA1: 20-bit two's complement per axis, left
 *        justified in three bytes (DATA1 bits 7:4 are data bits 3:0)
 *   0x2C RANGE: bits 1:0 = 01 for +-2 g (256,000 LSB/g; 3.9 ug per LSB)
 *   0x2D POWER_CTL: bit 0 STANDBY (1 at power-up: write 0 to measure)
 * Checks on every sample (adxl_parse): the status was read with DATA_RDY set (otherwise the same
 * sample again: ADXL_ERR_NOT_READY), no NVM_BUSY, and neither axis at the 20-bit full scale
 * (+524287 / -524288: ADXL_ERR_SATURATED). At start-up adxl_check_id compares the three identity
 * bytes (a missing chip reads 0x00 or 0xFF). A stuck reading (a chip that stopped converting
 * while DATA_RDY reads set) is the estimator's check (odom_fused.h, MN_ACCEL_STUCK).
 */
#ifndef FW_ADXL355_H
#define FW_ADXL355_H

#include <stdbool.h>
#include <stdint.h>

enum {
    ADXL_REG_DEVID_AD = 0x00,
    ADXL_REG_STATUS = 0x04,
    ADXL_REG_XDATA3 = 0x08,
    ADXL_REG_RANGE = 0x2C,
    ADXL_REG_POWER_CTL = 0x2D,
    ADXL_ID_AD = 0xAD,
    ADXL_ID_MST = 0x1D,
    ADXL_ID_PART = 0xED,
    ADXL_STATUS_DATA_RDY = 0x01,
    ADXL_STATUS_FIFO_OVR = 0x04,
    ADXL_STATUS_NVM_BUSY = 0x10,
    ADXL_RANGE_2G = 0x01,
    ADXL_SAMPLE_BYTES = 6 /* x and y: XDATA3..YDATA1 */
};

typedef enum adxl_result {
    ADXL_OK = 0,
    ADXL_ERR_ID = 1,        /* identity bytes wrong: no chip, or another one */
    ADXL_ERR_NOT_READY = 2, /* DATA_RDY clear: no new sample since the last read */
    ADXL_ERR_BUSY = 3,      /* NVM_BUSY: the chip is loading its trim, data not valid */
    ADXL_ERR_SATURATED = 4  /* an axis at full scale */
} adxl_result_t;

/* First byte of a register access. */
uint8_t adxl_cmd(uint8_t reg, bool read);

/* ADXL_OK when the three identity bytes (DEVID_AD, DEVID_MST, PARTID) are the ADXL355's. */
adxl_result_t adxl_check_id(const uint8_t id[3]);

/* One 20-bit axis from its three data bytes (DATA3, DATA2, DATA1), sign-extended. */
int32_t adxl_axis(const uint8_t b[3]);

/* Check the status byte and the six data bytes of x and y; on ADXL_OK (and on
 * ADXL_ERR_SATURATED, where the values are the full-scale ones) write the raw 20-bit readings. */
adxl_result_t adxl_parse(uint8_t status, const uint8_t data[ADXL_SAMPLE_BYTES], int32_t raw[2]);

/* A raw +-2 g reading as m/s^2: raw x 9.80665 / 256000. */
float adxl_raw_to_mps2(int32_t raw);

#endif /* FW_ADXL355_H */
