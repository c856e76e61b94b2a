/*
 * pil_encoder.h - quadrature encoder part (simavr style): drives two input pins of a chip (A, B)
 * with the edges the plant produced inside its last step, each at the cycle it happened.
 *
 * The plant is stepped ahead of the chips (the step covering [t, t + dt] is computed at t), so
 * every edge lies in the chip's future; the part keeps them in a queue and re-arms one cycle timer
 * on the next edge (one timer per encoder, whatever the edge rate: simavr has 64 timer slots).
 * The levels are put on the pins through the port's "external" state as well as its pin IRQ:
 * simavr 1.6 re-raises every input pin whose PORT bit is set (pull-up) on each PORT write, which
 * would otherwise overwrite the encoder level whenever the firmware touches another pin of the
 * same port.
 */
#ifndef PIL_ENCODER_H
#define PIL_ENCODER_H

#include <stdint.h>
#include "sim_avr.h"
#include "sim_irq.h"
#include "pil_pins.h"

/* Output IRQs (simavr style) carrying the two channel levels as they change, for tracing (VCD) or
 * other listeners; the pins themselves are driven through the port (see above). */
enum {
    ENC_IRQ_OUT_A = 0,
    ENC_IRQ_OUT_B,
    ENC_IRQ_COUNT
};

enum { PIL_ENC_QUEUE = 8192 }; /* edges; > 2 plant steps at 4 m/s with 1 ms steps */

typedef struct pil_encoder {
    avr_t *avr;
    avr_irq_t *irq;                 /* ENC_IRQ_COUNT IRQs */
    pil_pin_t pin_a, pin_b;
    struct avr_ioport_t *port_a, *port_b;
    struct { avr_cycle_count_t cycle; uint8_t a, b; } q[PIL_ENC_QUEUE];
    uint32_t head, tail;            /* ring indices: pop at head, push at tail */
    uint8_t a, b;                   /* levels currently on the pins */
    int frozen;                     /* fault: pins keep their levels, edges are discarded */
    uint64_t edges_out, edges_dropped, edges_late;
    avr_cycle_count_t max_delay_cycles;   /* largest (applied cycle - edge cycle) */
    uint64_t sum_delay_cycles;
} pil_encoder_t;

/* Attach to pins A and B of the chip and put the initial levels (a, b) on them; 0 on success. */
int pil_encoder_init(avr_t *avr, pil_encoder_t *enc, pil_pin_t pin_a, pil_pin_t pin_b, uint8_t a, uint8_t b);

/* Queue one edge: at absolute chip cycle `cycle` the pins become (a, b). Edges must be pushed in
 * time order. An edge whose cycle is already past is applied at the next timer run (counted
 * late); max_delay_cycles / sum_delay_cycles measure applied cycle - edge cycle for every edge
 * (a timer runs between instructions, so a few cycles at most). */
void pil_encoder_push(pil_encoder_t *enc, avr_cycle_count_t cycle, uint8_t a, uint8_t b);

/* Fault: freeze (1) or release (0) the pins. */
void pil_encoder_freeze(pil_encoder_t *enc, int frozen);

#endif
