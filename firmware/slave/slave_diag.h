/*
 * firmware/slave/slave_diag.h - the slave's diagnostic counters, one global struct
 * `fw_slave_diag` readable by name (avr-nm) from simavr or a debugger. uint16_t fields only:
 * the same layout on the AVR and on a PC.
 */
#ifndef FW_SLAVE_DIAG_H
#define FW_SLAVE_DIAG_H

#include <stdint.h>

typedef struct fw_slave_diag {
    uint16_t idle_spins_full;  /* spins of hal_tick_wait() in a whole idle tick (boot calibration) */
    uint16_t load_permille;    /* CPU load over the last second, 0.1 % */
    uint16_t overruns;         /* RPM-loop ticks that ended after the next was due */
    uint16_t watchdog_trips;   /* times the link watchdog braked the motors */
    uint16_t setpoints;        /* valid setpoint frames */
    uint16_t rejects;          /* frames rejected by the decoder + UART errors */
} fw_slave_diag_t;

#endif /* FW_SLAVE_DIAG_H */
