/*
 * pil_lmd18200.h - the inputs of two LMD18200 H-bridges seen from an ATmega32 slave: the PWM duty
 * on OC1A / OC1B (Timer1), and a DIR and a BRAKE pin per motor.
 *
 * The duty is read from the chip's Timer1 registers each time the plant samples it (the plant
 * averages the PWM over its step, so the duty is the quantity it needs, not the pin waveform):
 * TOP from the waveform mode (8/9/10-bit fast PWM 5-7, ICR1 in 14, OCR1A in 15, CTC 4/12 give no
 * PWM), duty = (OCR1x + 1) / (TOP + 1) in non-inverting mode (COM1x = 2), 1 - that in inverting
 * mode (3); OCR1x = 0 gives the datasheet's one-count spike. With the compare output disconnected
 * (COM1x = 0 or 1) or the timer stopped (CS1 = 0) the pin is a plain output and the duty is its
 * level (0 or 1). A pin that is not an output (DDR bit clear) reads as 0: the driver input has
 * its pull-down.
 * DIR and BRAKE are read from the IOPORT pin IRQs (the level the firmware drives).
 */
#ifndef PIL_LMD18200_H
#define PIL_LMD18200_H

#include <stdint.h>
#include "sim_avr.h"
#include "sim_irq.h"
#include "pil_pins.h"


typedef struct pil_motor_pins {
    pil_pin_t dir;
    pil_pin_t brake;
    int brake_active_high;  /* 1: BRAKE pin high = brake (LMD18200 pin 3 is active high) */
} pil_motor_pins_t;

typedef struct pil_lmd18200 {
    avr_t *avr;
    pil_motor_pins_t pins[2];       /* motor 0 on OC1A, motor 1 on OC1B */
    avr_irq_t *dir_irq[2], *brake_irq[2];
    avr_irq_t *oc_irq[2];           /* OC1A (PD5), OC1B (PD4) as port pins */
    avr_irq_t *ddr_irq;             /* port D direction register */
} pil_lmd18200_t;

typedef struct pil_motor_in {
    double duty;    /* 0..1 */
    int dir;        /* level of the DIR pin */
    int brake;      /* 1 = brake requested */
} pil_motor_in_t;

int pil_lmd18200_init(avr_t *avr, pil_lmd18200_t *p, const pil_motor_pins_t pins[2]);

/* Sample the inputs of both drivers now. */
void pil_lmd18200_sample(const pil_lmd18200_t *p, pil_motor_in_t out[2]);

/* Duty implied by a Timer1 configuration; exposed for the unit test. */
double pil_timer1_duty(uint8_t tccr1a, uint8_t tccr1b, uint16_t ocr, uint16_t icr, uint16_t ocr1a,
                       int channel, int gpio_level);

#endif
