/* pil_lmd18200.c - PWM / DIR / BRAKE inputs of two LMD18200s from an ATmega32; see the header. */
#include "pil_lmd18200.h"

#include <stddef.h>

#include "avr_ioport.h"

/* ATmega32 data-space addresses (I/O address + 0x20), datasheet "Register Summary". */
enum {
    M32_ICR1L = 0x46, M32_ICR1H = 0x47,
    M32_OCR1BL = 0x48, M32_OCR1BH = 0x49,
    M32_OCR1AL = 0x4A, M32_OCR1AH = 0x4B,
    M32_TCCR1B = 0x4E, M32_TCCR1A = 0x4F,
};

int pil_lmd18200_init(avr_t *avr, pil_lmd18200_t *p, const pil_motor_pins_t pins[2])
{
    p->avr = avr;
    for (int m = 0; m < 2; m++) {
        p->pins[m] = pins[m];
        p->dir_irq[m] = pil_pin_irq(avr, pins[m].dir);
        p->brake_irq[m] = pil_pin_irq(avr, pins[m].brake);
        if (p->dir_irq[m] == NULL || p->brake_irq[m] == NULL) {
            return -1;
        }
    }
    /* ATmega32: OC1A = PD5, OC1B = PD4. */
    p->oc_irq[0] = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('D'), 5);
    p->oc_irq[1] = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('D'), 4);
    p->ddr_irq = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('D'), IOPORT_IRQ_DIRECTION_ALL);
    return (p->oc_irq[0] && p->oc_irq[1] && p->ddr_irq) ? 0 : -1;
}

double pil_timer1_duty(uint8_t tccr1a, uint8_t tccr1b, uint16_t ocr, uint16_t icr, uint16_t ocr1a,
                       int channel, int gpio_level)
{
    unsigned wgm = (unsigned)(tccr1a & 0x03u) | ((unsigned)(tccr1b >> 3) & 0x03u) << 2;
    unsigned com = channel == 0 ? (tccr1a >> 6) & 0x03u : (tccr1a >> 4) & 0x03u;
    unsigned cs = tccr1b & 0x07u;
    unsigned top;
    switch (wgm) {
    case 5: top = 0x00FF; break;
    case 6: top = 0x01FF; break;
    case 7: top = 0x03FF; break;
    case 14: top = icr; break;
    case 15: top = ocr1a; break;
    default: top = 0; break; /* not a PWM mode simavr implements: no waveform */
    }
    if (top == 0 || cs == 0 || com < 2 || (wgm == 15 && channel == 0)) {
        return gpio_level ? 1.0 : 0.0;
    }
    double duty = ocr >= top ? 1.0 : ((double)ocr + 1.0) / ((double)top + 1.0);
    return com == 3 ? 1.0 - duty : duty;
}

void pil_lmd18200_sample(const pil_lmd18200_t *p, pil_motor_in_t out[2])
{
    const uint8_t *d = p->avr->data;
    uint16_t icr = (uint16_t)(d[M32_ICR1L] | d[M32_ICR1H] << 8);
    uint16_t ocra = (uint16_t)(d[M32_OCR1AL] | d[M32_OCR1AH] << 8);
    uint16_t ocrb = (uint16_t)(d[M32_OCR1BL] | d[M32_OCR1BH] << 8);
    uint32_t ddr = p->ddr_irq->value;
    for (int m = 0; m < 2; m++) {
        int oc_bit = m == 0 ? 5 : 4;
        int is_output = (ddr >> oc_bit) & 1u;
        double duty = pil_timer1_duty(d[M32_TCCR1A], d[M32_TCCR1B], m == 0 ? ocra : ocrb, icr, ocra, m,
                                      (int)(p->oc_irq[m]->value & 1u));
        out[m].duty = is_output ? duty : 0.0;
        out[m].dir = (int)(p->dir_irq[m]->value & 1u);
        int brake_level = (int)(p->brake_irq[m]->value & 1u);
        out[m].brake = p->pins[m].brake_active_high ? brake_level : !brake_level;
    }
}
