/* pil_adxl355.c - ADXL355 accelerometer part; see pil_adxl355.h for the register model. */
#include "pil_adxl355.h"

#include <math.h>
#include <string.h>

#include "avr_spi.h"
#include "sim_io.h"

enum { R_STATUS = 0x04, R_XDATA3 = 0x08, R_RANGE = 0x2C, R_POWER = 0x2D };

void pil_adxl355_reset(pil_adxl355_t *a)
{
    memset(a->reg, 0, sizeof a->reg);
    a->reg[0x00] = 0xAD;
    a->reg[0x01] = 0x1D;
    a->reg[0x02] = 0xED;
    a->reg[R_RANGE] = 0x81; /* I2C high speed bit, +-2 g */
    a->reg[R_POWER] = 0x01; /* standby */
}

static double lsb_per_g(const pil_adxl355_t *a)
{
    switch (a->reg[R_RANGE] & 3u) {
    case 2:
        return 128000.0;
    case 3:
        return 64000.0;
    default:
        return 256000.0;
    }
}

static void put_axis(pil_adxl355_t *a, uint8_t r, double g)
{
    double v = floor(g * lsb_per_g(a) + 0.5);
    if (v > 524287.0) {
        v = 524287.0;
    } else if (v < -524288.0) {
        v = -524288.0;
    }
    uint32_t u = (uint32_t)(int32_t)v & 0xFFFFFu;
    a->reg[r] = (uint8_t)(u >> 12);
    a->reg[r + 1] = (uint8_t)(u >> 4);
    a->reg[r + 2] = (uint8_t)((u & 0xFu) << 4);
}

void pil_adxl355_set_accel(pil_adxl355_t *a, double ax_mps2, double ay_mps2)
{
    if ((a->reg[R_POWER] & 1u) || a->stuck) {
        if (a->stuck) {
            a->reg[R_STATUS] |= 1u; /* a stuck chip still says "new data" */
        }
        return;
    }
    put_axis(a, R_XDATA3, ax_mps2 / 9.80665);
    put_axis(a, R_XDATA3 + 3, ay_mps2 / 9.80665);
    put_axis(a, R_XDATA3 + 6, 1.0);
    a->reg[R_STATUS] |= 1u;
    a->samples++;
}

void pil_adxl355_select(pil_adxl355_t *a, int low)
{
    if (low && !a->cs_low) {
        a->byte_index = 0;
    } else if (!low && a->cs_low && a->byte_index > 0) {
        a->transfers++;
    }
    a->cs_low = low;
}

uint8_t pil_adxl355_exchange(pil_adxl355_t *a, uint8_t byte_in)
{
    uint8_t out = 0x00;
    if (a->byte_index == 0) {
        a->addr = (uint8_t)(byte_in >> 1);
        a->reading = byte_in & 1u;
    } else {
        const uint8_t r = a->addr;
        if (r < sizeof a->reg) {
            if (a->reading) {
                out = a->reg[r];
                if (r == R_XDATA3) {
                    a->reg[R_STATUS] &= (uint8_t)~1u; /* reading the data clears DATA_RDY */
                }
            } else if (r == R_RANGE || r == R_POWER) {
                a->reg[r] = byte_in;
            }
        }
        if (a->reading) {
            a->addr = (uint8_t)(r + 1); /* auto-increment */
        }
    }
    a->byte_index++;
    return a->dropped ? 0x00 : out;
}

static void on_cs(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    pil_adxl355_select(param, (value & 1u) == 0);
}

static void on_mosi(struct avr_irq_t *irq, uint32_t value, void *param)
{
    pil_adxl355_t *a = param;
    (void)irq;
    if (!a->cs_low) {
        return; /* not selected: the other chip on the bus answers */
    }
    avr_raise_irq(a->irq + ADXL_IRQ_MISO, pil_adxl355_exchange(a, (uint8_t)(value & 0xFFu)));
}

static const char *adxl_irq_names[ADXL_IRQ_COUNT] = {
    [ADXL_IRQ_MOSI] = "8<adxl355.mosi",
    [ADXL_IRQ_CS] = "<adxl355.cs",
    [ADXL_IRQ_MISO] = "8>adxl355.miso",
};

int pil_adxl355_init(avr_t *avr, pil_adxl355_t *a, pil_pin_t cs)
{
    memset(a, 0, sizeof(*a));
    a->avr = avr;
    a->cs = cs;
    pil_adxl355_reset(a);
    avr_irq_t *spi_out = avr_io_getirq(avr, AVR_IOCTL_SPI_GETIRQ(0), SPI_IRQ_OUTPUT);
    avr_irq_t *spi_in = avr_io_getirq(avr, AVR_IOCTL_SPI_GETIRQ(0), SPI_IRQ_INPUT);
    avr_irq_t *cs_irq = pil_pin_irq(avr, cs);
    if (spi_out == NULL || spi_in == NULL || cs_irq == NULL) {
        return -1;
    }
    a->irq = avr_alloc_irq(&avr->irq_pool, 0, ADXL_IRQ_COUNT, adxl_irq_names);
    avr_irq_register_notify(a->irq + ADXL_IRQ_MOSI, on_mosi, a);
    avr_irq_register_notify(a->irq + ADXL_IRQ_CS, on_cs, a);
    avr_connect_irq(spi_out, a->irq + ADXL_IRQ_MOSI);
    avr_connect_irq(a->irq + ADXL_IRQ_MISO, spi_in);
    avr_connect_irq(cs_irq, a->irq + ADXL_IRQ_CS);
    return 0;
}
