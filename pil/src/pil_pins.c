/* pil_pins.c - see pil_pins.h. */
#include "pil_pins.h"

#include <ctype.h>
#include <string.h>

#include "avr_ioport.h"
#include "sim_io.h"

int pil_pin_parse(const char *s, pil_pin_t *pin)
{
    if (s == NULL) {
        return -1;
    }
    if ((s[0] == 'P' || s[0] == 'p') && isalpha((unsigned char)s[1])) {
        s++;
    }
    if (!isalpha((unsigned char)s[0]) || !isdigit((unsigned char)s[1]) || s[2] != '\0') {
        return -1;
    }
    pin->port = (char)toupper((unsigned char)s[0]);
    pin->bit = (uint8_t)(s[1] - '0');
    return pin->bit <= 7 ? 0 : -1;
}

avr_irq_t *pil_pin_irq(avr_t *avr, pil_pin_t pin)
{
    return avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ(pin.port), pin.bit);
}

static avr_ioport_t *find_port(avr_t *avr, char name)
{
    for (avr_io_t *io = avr->io_port; io != NULL; io = io->next) {
        if (io->kind != NULL && strcmp(io->kind, "port") == 0 && ((avr_ioport_t *)io)->name == name) {
            return (avr_ioport_t *)io;
        }
    }
    return NULL;
}

struct avr_ioport_t *pil_pin_port(avr_t *avr, pil_pin_t pin)
{
    return find_port(avr, pin.port);
}

int pil_pin_drive(avr_t *avr, pil_pin_t pin, int level)
{
    avr_ioport_t *port = find_port(avr, pin.port);
    if (port == NULL) {
        return -1;
    }
    pil_pin_drive_port(port, pin.bit, level);
    return 0;
}

void pil_pin_drive_port(struct avr_ioport_t *port, uint8_t bit, int level)
{
    uint8_t mask = (uint8_t)(1u << bit);
    port->external.pull_mask |= mask;
    if (level) {
        port->external.pull_value |= mask;
    } else {
        port->external.pull_value &= (uint8_t)~mask;
    }
    avr_raise_irq(port->io.irq + bit, level ? 1u : 0u);
}
