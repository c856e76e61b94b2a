/* pil_adxrs450.c - ADXRS450 gyro part; see pil_adxrs450.h for the frame layout. */
#include "pil_adxrs450.h"

#include <string.h>

#include "avr_spi.h"
#include "sim_io.h"

int pil_parity_odd32(uint32_t x)
{
    x ^= x >> 16;
    x ^= x >> 8;
    x ^= x >> 4;
    x ^= x >> 2;
    x ^= x >> 1;
    return (int)(x & 1u);
}

static uint32_t with_parity(uint32_t r)
{
    r &= ~((1u << 28) | 1u);
    if (!pil_parity_odd32(r >> 16)) {
        r |= 1u << 28; /* P0: bits 31:16 odd */
    }
    if (!pil_parity_odd32(r)) {
        r |= 1u; /* P1: whole word odd */
    }
    return r;
}

uint32_t pil_adxrs450_respond(uint32_t cmd, int16_t rate_lsb, int first_frame)
{
    uint32_t r;
    if (first_frame) {
        /* start-up: ST = 00, PLL, Q, NVM, POR, PWR, CST, CHK fault bits set */
        return with_parity(0xFEu);
    }
    if (!pil_parity_odd32(cmd)) {
        /* SPI parity error: invalid data, fault bits PWR/CST/CHK as the chip flags it */
        return with_parity(0x0Eu);
    }
    switch (cmd >> 29) {
    case 0x1: /* sensor data */
        r = (1u << 26) | ((uint32_t)(uint16_t)rate_lsb << 10);
        if (cmd & 0x2u) {
            r = (2u << 26) | 0xFEu; /* CHK: self-test response, fault bits set */
        }
        return with_parity(r);
    case 0x4: { /* register read: 100 A8..A0 at 25:17 */
        uint32_t addr = (cmd >> 17) & 0x1FFu;
        uint16_t v = 0;
        if (addr == 0x00) {
            v = (uint16_t)rate_lsb; /* RATE1:RATE0 */
        } else if (addr == 0x0C) {
            v = 0x5201; /* PID1:PID0, part ID 0x52xx */
        }
        /* read response: bits 31:29 = 011, data D15..D0 at 20:5 */
        r = (0x3u << 29) | ((uint32_t)v << 5);
        return with_parity(r);
    }
    case 0x2: /* register write: acknowledge with the written data */
        r = (0x1u << 29) | (((cmd >> 1) & 0xFFFFu) << 5);
        return with_parity(r);
    default:
        return with_parity(0x0Eu);
    }
}

static void on_cs(struct avr_irq_t *irq, uint32_t value, void *param)
{
    pil_adxrs450_t *g = param;
    (void)irq;
    int low = (value & 1u) == 0;
    if (low && !g->cs_low) {
        g->byte_index = 0;
        g->cmd = 0;
        g->response = g->next_response;
    } else if (!low && g->cs_low) {
        if (g->byte_index == 4) {
            g->frames++;
            if (!pil_parity_odd32(g->cmd)) {
                g->bad_cmd_parity++;
            }
            g->next_response = pil_adxrs450_respond(g->cmd, g->rate_lsb, g->powered_frames == 0);
            g->powered_frames++;
            if (g->bad_parity_every != 0 && g->frames % g->bad_parity_every == 0) {
                g->next_response ^= 1u;
                g->bad_parity_sent++;
            }
            if (g->invalid_data) {
                g->next_response = with_parity(g->next_response & ~(3u << 26));
            }
            if (g->corrupt_next > 0) {
                g->next_response ^= 1u << 20;
                g->corrupt_next--;
                g->corrupted_sent++;
            }
        } else if (g->byte_index != 0) {
            g->short_frames++;
        }
    }
    g->cs_low = low;
}

static void on_mosi(struct avr_irq_t *irq, uint32_t value, void *param)
{
    pil_adxrs450_t *g = param;
    (void)irq;
    uint8_t out = 0xFF; /* CS high: MISO floats high (pull-up) */
    if (g->cs_low) {
        if (g->byte_index < 4) {
            g->cmd = (g->cmd << 8) | (value & 0xFFu);
            out = (uint8_t)(g->response >> (24 - 8 * g->byte_index));
            g->byte_index++;
        } else {
            out = 0x00;
        }
        if (g->dropped) {
            out = 0x00;
        }
    }
    avr_raise_irq(g->irq + ADX_IRQ_MISO, out);
}

static const char *adx_irq_names[ADX_IRQ_COUNT] = {
    [ADX_IRQ_MOSI] = "8<adxrs450.mosi",
    [ADX_IRQ_CS] = "<adxrs450.cs",
    [ADX_IRQ_MISO] = "8>adxrs450.miso",
};

int pil_adxrs450_init(avr_t *avr, pil_adxrs450_t *g, pil_pin_t cs)
{
    memset(g, 0, sizeof(*g));
    g->avr = avr;
    g->cs = cs;
    g->cs_low = 0;
    /* AVR_SPI_DECLARE leaves the SPI unit's name 0 (not '0') on both cores */
    avr_irq_t *spi_out = avr_io_getirq(avr, AVR_IOCTL_SPI_GETIRQ(0), SPI_IRQ_OUTPUT);
    avr_irq_t *spi_in = avr_io_getirq(avr, AVR_IOCTL_SPI_GETIRQ(0), SPI_IRQ_INPUT);
    avr_irq_t *cs_irq = pil_pin_irq(avr, cs);
    if (spi_out == NULL || spi_in == NULL || cs_irq == NULL) {
        return -1;
    }
    g->irq = avr_alloc_irq(&avr->irq_pool, 0, ADX_IRQ_COUNT, adx_irq_names);
    avr_irq_register_notify(g->irq + ADX_IRQ_MOSI, on_mosi, g);
    avr_irq_register_notify(g->irq + ADX_IRQ_CS, on_cs, g);
    avr_connect_irq(spi_out, g->irq + ADX_IRQ_MOSI);
    avr_connect_irq(g->irq + ADX_IRQ_MISO, spi_in);
    avr_connect_irq(cs_irq, g->irq + ADX_IRQ_CS);
    g->next_response = pil_adxrs450_respond(0, 0, 1);
    return 0;
}

void pil_adxrs450_set_rate(pil_adxrs450_t *g, int16_t rate_lsb)
{
    g->rate_lsb = rate_lsb;
}
