/*
 * pil_marker.h - measures a loop from a marker pin the firmware holds high while the loop body
 * runs (hal/pins.h: master PA0 = position loop, slave PC0 = RPM loop): iterations, busy cycles,
 * longest iteration, longest gap between starts, and overruns (an iteration longer than the tick
 * period, or a start more than 1.5 periods after the previous one, i.e. a missed tick).
 */
#ifndef PIL_MARKER_H
#define PIL_MARKER_H

#include <stdint.h>
#include "sim_avr.h"
#include "pil_pins.h"

typedef struct pil_marker {
    avr_t *avr;
    avr_cycle_count_t period_cycles;    /* nominal tick period */
    avr_cycle_count_t rise, last_rise, first_rise;
    int high;
    uint64_t iterations, busy_cycles, min_cycles, max_cycles, max_gap_cycles, overruns, missed_ticks;
} pil_marker_t;

int pil_marker_init(avr_t *avr, pil_marker_t *m, pil_pin_t pin, double tick_hz);

/* Load in % of the time since the first iteration started, up to cycle `now`. */
double pil_marker_load_pct(const pil_marker_t *m, avr_cycle_count_t now);

#endif
