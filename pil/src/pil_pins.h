/*
 * pil_pins.h - naming and driving the pins of a simulated chip from the outside.
 */
#ifndef PIL_PINS_H
#define PIL_PINS_H

#include <stdint.h>
#include "sim_avr.h"
#include "sim_irq.h"

typedef struct pil_pin {
    char port;      /* 'A'..'L' */
    uint8_t bit;    /* 0..7 */
} pil_pin_t;

/* Parse "D6" or "PD6" -> {'D', 6}; 0 on success. */
int pil_pin_parse(const char *s, pil_pin_t *pin);

/* The IOPORT IRQ of a pin (its level as the firmware drives it, or as driven from outside). */
avr_irq_t *pil_pin_irq(avr_t *avr, pil_pin_t pin);

/* Drive an input pin from outside to `level` (0/1), as an external push-pull source: sets the
 * port's external state (so pull-up re-evaluation keeps it) and raises the pin IRQ (so PINx,
 * INTn and the other listeners see the edge now). 0 on success, -1 if the port does not exist. */
int pil_pin_drive(avr_t *avr, pil_pin_t pin, int level);

/* The same with the port looked up once (per-edge use): pil_pin_port() returns NULL for a port
 * the chip does not have. */
struct avr_ioport_t;
struct avr_ioport_t *pil_pin_port(avr_t *avr, pil_pin_t pin);
void pil_pin_drive_port(struct avr_ioport_t *port, uint8_t bit, int level);

#endif
