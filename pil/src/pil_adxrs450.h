/*
 * pil_adxrs450.h - Analog Devices ADXRS450 yaw-rate gyro on a chip's SPI (simavr part).
 *
 * Wiring: the master's SPI (MOSI bytes arrive on SPI_IRQ_OUTPUT, the reply goes to SPI_IRQ_INPUT
 * in the same callback, so the firmware reads it from SPDR when SPIF rises) and one chip-select
 * pin (active low). A frame is the 4 bytes clocked while CS is low, MSB first.
 *
 * Protocol (ADXRS450 datasheet, "SPI communication protocol"): full duplex, the response to a
 * command comes in the NEXT frame. Command bits 31:29 select sensor data (001), read (100) or
 * write (010); bit 1 is CHK (request self-test fault bits), bit 0 = P makes the 32-bit command odd
 * parity. Sensor-data response:
 *   31:29 SQ2..SQ0 (0)  28 P0  27:26 ST (01 = valid rate data, 00 = invalid, 10 = self-test)
 *   25:10 rate, two's complement, 80 LSB per deg/s   9:8 zero
 *   7 PLL 6 Q 5 NVM 4 POR 3 PWR 2 CST 1 CHK 0 P1
 * P0 gives bits 31:16 odd parity, P1 gives the whole 32-bit word odd parity.
 * The first frame after power-up answers with all fault bits set and ST = 00 (as the chip does
 * during start-up); a command with even parity is answered with ST = 00 and the fault bits of a
 * "SPI error" (bit 3..1 as CHK response); read commands answer the rate register (0x00) and the
 * part ID (0x0C: 0x5200 + revision) with ST = 11 and 16 data bits at 20:5.
 *
 * Faults: drop (MISO stuck low: every byte reads 0x00, a frame with even parity),
 * bad_parity_every (every Nth response has P1 flipped), corrupt_next (the next N responses have
 * one rate bit flipped, bit 20: both parities wrong, as a disturbed wire gives) and invalid_data
 * (every response has ST = 00, the chip's "data invalid" status, with correct parity).
 */
#ifndef PIL_ADXRS450_H
#define PIL_ADXRS450_H

#include <stdint.h>
#include "sim_avr.h"
#include "pil_pins.h"

/* The part's pins as IRQs (simavr style), wired by pil_adxrs450_init with avr_connect_irq:
 * SPI_IRQ_OUTPUT -> ADX_IRQ_MOSI, ADX_IRQ_MISO -> SPI_IRQ_INPUT, CS port pin -> ADX_IRQ_CS. */
enum {
    ADX_IRQ_MOSI = 0, /* in: one byte from the master */
    ADX_IRQ_CS,       /* in: chip-select level (active low) */
    ADX_IRQ_MISO,     /* out: the byte shifted back */
    ADX_IRQ_COUNT
};

typedef struct pil_adxrs450 {
    avr_t *avr;
    avr_irq_t *irq;             /* ADX_IRQ_COUNT IRQs */
    pil_pin_t cs;
    int cs_low;
    int byte_index;             /* 0..3 inside the current frame */
    uint32_t cmd;               /* command being clocked in */
    uint32_t response;          /* response being clocked out (to the previous command) */
    uint32_t next_response;     /* built from the last complete command */
    int16_t rate_lsb;           /* latest plant reading */
    int powered_frames;         /* frames since power-up */
    /* faults */
    int dropped;
    uint32_t bad_parity_every;
    uint32_t corrupt_next;
    int invalid_data;
    /* counters */
    uint64_t frames, bad_cmd_parity, short_frames, bad_parity_sent, corrupted_sent;
} pil_adxrs450_t;

/* Attach to SPI unit 0 of the chip and to the CS pin; 0 on success. */
int pil_adxrs450_init(avr_t *avr, pil_adxrs450_t *g, pil_pin_t cs);

/* The plant's current reading, LSB as the chip reports it (80 LSB per deg/s, saturating). */
void pil_adxrs450_set_rate(pil_adxrs450_t *g, int16_t rate_lsb);

/* Response word for a command, given the current rate; exposed for the unit test. */
uint32_t pil_adxrs450_respond(uint32_t cmd, int16_t rate_lsb, int first_frame);

/* 1 if x has an odd number of set bits. */
int pil_parity_odd32(uint32_t x);

#endif
