/*
 * pil_adxl355.h - Analog Devices ADXL355 accelerometer on a chip's SPI (simavr part), beside the
 * ADXRS450 on the same bus with its own chip select.
 *
 * Wiring as pil_adxrs450.h: MOSI bytes on SPI_IRQ_OUTPUT, the reply to SPI_IRQ_INPUT in the same
 * callback, one chip-select pin (active low). A transfer is: command byte (address << 1 | R/W),
 * then data bytes; reads auto-increment the address (ADXL355 datasheet, "Serial communications").
 * Register model: 0x00..0x02 identity (0xAD, 0x1D, 0xED), 0x04 STATUS (DATA_RDY set by each new
 * sample, cleared when 0x08.. XDATA3 is read), 0x08..0x10 X, Y, Z 20-bit two's complement left
 * justified (Z reads +1 g: the chip lies flat), 0x2C RANGE (01 = +-2 g after reset, 256,000 LSB/g;
 * 10 = +-4 g, 11 = +-8 g halve and quarter it), 0x2D POWER_CTL (bit 0 STANDBY, 1 after reset: the
 * data registers read 0 until it is cleared). Readings saturate at the 20-bit full scale.
 *
 * Faults: drop (MISO stuck low: every byte reads 0x00, so the identity check fails), stuck (the
 * data registers keep the last sample while DATA_RDY keeps being set: what the estimator's stuck
 * check must catch).
 */
#ifndef PIL_ADXL355_H
#define PIL_ADXL355_H

#include <stdint.h>
#include "sim_avr.h"
#include "pil_pins.h"

enum {
    ADXL_IRQ_MOSI = 0,
    ADXL_IRQ_CS,
    ADXL_IRQ_MISO,
    ADXL_IRQ_COUNT
};

typedef struct pil_adxl355 {
    avr_t *avr;
    avr_irq_t *irq;
    pil_pin_t cs;
    int cs_low;
    int byte_index;        /* bytes since CS fell */
    uint8_t addr;          /* register of the next data byte */
    int reading;           /* 1: read transfer */
    uint8_t reg[0x30];     /* register file */
    /* faults */
    int dropped;
    int stuck;
    /* counters */
    uint64_t transfers, samples;
} pil_adxl355_t;

/* Attach to SPI unit 0 of the chip and to the CS pin; 0 on success. */
int pil_adxl355_init(avr_t *avr, pil_adxl355_t *a, pil_pin_t cs);

/* Registers after power-up (identity, RANGE = +-2 g, POWER_CTL = standby, data 0). */
void pil_adxl355_reset(pil_adxl355_t *a);

/* A new sample from the plant (robot-frame x, y in m/s^2; z reads +1 g): raw = a / 9.80665 x
 * LSB per g of the range, saturated at the 20-bit full scale; sets DATA_RDY. Ignored while in
 * standby or with the stuck fault. */
void pil_adxl355_set_accel(pil_adxl355_t *a, double ax_mps2, double ay_mps2);

/* One SPI byte exchanged (the callback's logic, exposed for the unit test): byte_in is what the
 * master shifts out while CS is low; returns what the chip shifts back. */
uint8_t pil_adxl355_exchange(pil_adxl355_t *a, uint8_t byte_in);

/* Chip-select edge (the callback's logic, exposed for the unit test): low = 1 when selected. */
void pil_adxl355_select(pil_adxl355_t *a, int low);

#endif
