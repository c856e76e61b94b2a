/*
 * firmware/master/adxrs450.h - ADXRS450 yaw-rate gyro: 32-bit SPI frames (portable C, no I/O).
 *
 * Command (MOSI) for sensor data: bit 29 SQ/SEN = 1, bit 1 CHK (self-test request), bit 0 P so
 * that the 32-bit word has odd parity: 0x20000000 (normal), 0x20000003 (with CHK).
 * Response (MISO) to the PREVIOUS command:
 *   31..29 SQ2..SQ0   28 P0 (odd parity over bits 31..16)   27..26 ST (01 = valid rate data)
 *   25..10 rate, int16, 80 LSB per deg/s, counter-clockwise positive (chip z up)
 *   9..8 unused   7 PLL  6 Q  5 NVM  4 POR  3 PWR  2 CST  1 CHK   0 P (odd parity, all 32 bits)
 * A frame is accepted only with both parities right, ST = 01 and none of PLL/Q/NVM/PWR/CST/CHK
 * set (POR only says the chip restarted since the last read; it is reported, not a fault).
 */
#ifndef FW_ADXRS450_H
#define FW_ADXRS450_H

#include <stdbool.h>
#include <stdint.h>

#include "mecanav/mn_types.h"

enum {
    ADX_LSB_PER_DPS = 80,
    ADX_STARTUP_FRAMES = 4 /* frames after power-up whose answers are ignored (CHK sequence) */
};

typedef enum adx_result {
    ADX_OK = 0,
    ADX_ERR_PARITY = 1, /* P or P0 wrong: frame corrupted on the wire */
    ADX_ERR_STATUS = 2, /* ST != 01: not rate data (error or self-test answer) */
    ADX_ERR_FAULT = 3   /* a fault bit set (PLL, Q, NVM, PWR, CST, CHK) */
} adx_result_t;

enum { ADX_FAULT_MASK = 0xEEu, ADX_BIT_POR = 0x10u };

/* Sensor-data command word with the parity bit set; chk requests the self-test sequence. */
uint32_t adx_command(bool chk);

/* True when the 32 bits of w have odd parity. */
bool adx_odd_parity32(uint32_t w);

/* Check one response; on ADX_OK write the rate in sensor LSB (1/80 deg/s, counter-clockwise
 * positive). The fault/status bits (7..1) are written to *status_bits in every case. */
adx_result_t adx_parse(uint32_t frame, int16_t *rate_lsb, uint8_t *status_bits);

/* A rate in sensor LSB as 2^-16 rad/s (the fixed-point odometry's unit): lsb * 2^16 pi / 180 / 80
 * (14.29774) with two 16 x 16 bit multiplies, rounded to nearest: within 0.5 unit + 1e-6 of the
 * value (the constant's own error is 5.3e-7 relative). */
int32_t adx_lsb_to_q16radps(int16_t lsb);

#endif /* FW_ADXRS450_H */
