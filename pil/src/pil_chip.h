/*
 * pil_chip.h - one simulated chip from an ELF file (libsimavr 1.6), set up the same way for every
 * harness (mecanav-pil, the firmware tests and cycle counts in tests/firmware/fwsim.c, the cycle
 * benches' runner tools/avr_cycles.c):
 *   - the ELF's .mmcu section, when present, must name the chip asked for;
 *   - the clock is f_hz (simavr's loader resets it; set again after loading);
 *   - avr->sleep is a no-op (simavr's default sleeps to wall-clock time on SLEEP);
 *   - INTn strict level triggering is off: with it, a low level on INTn while ISCn = 00 (the
 *     reset value) starts a per-cycle poll that keeps raising the interrupt while the pin stays
 *     low, whatever ISCn becomes later; without it level mode behaves as falling edge, which no
 *     firmware here uses (docs/pins.md: any-edge);
 *   - every USART's STDIO line printing and poll-sleep (usleep while the firmware polls UCSRA)
 *     are off (pil_uart_quiet).
 * simavr's own messages go through pil_chip_logger(): errors and warnings to stderr, its chatter
 * ("Loaded 1680 .text") only when verbose, so that stdout carries the harness's own lines.
 */
#ifndef PIL_CHIP_H
#define PIL_CHIP_H

#include <stdint.h>
#include "sim_avr.h"

/* Install the logger (once per process); verbose = 1 also prints simavr's chatter. */
void pil_chip_logger(int verbose);

/* Load `path` on a new `mcu` ("atmega2560", "atmega32") at f_hz; NULL with a message on stderr
 * (prefixed by `who`) if the file cannot be read, is built for another chip or simavr lacks it. */
avr_t *pil_chip_load(const char *who, const char *path, const char *mcu, uint32_t f_hz);

/* Turn off USART `name`'s ('0'..'3') STDIO line printing and poll-sleep, the simavr conveniences
 * that distort timing; nothing if the chip has no such USART. */
void pil_uart_quiet(avr_t *avr, char name);

#endif
