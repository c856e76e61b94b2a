/* pil_encoder.c - quadrature encoder part; see pil_encoder.h. */
#include "pil_encoder.h"

#include <string.h>

static const char *enc_irq_names[ENC_IRQ_COUNT] = {
    [ENC_IRQ_OUT_A] = ">encoder.a",
    [ENC_IRQ_OUT_B] = ">encoder.b",
};

static avr_cycle_count_t enc_timer(avr_t *avr, avr_cycle_count_t when, void *param)
{
    pil_encoder_t *enc = param;
    (void)when;
    while (enc->head != enc->tail && enc->q[enc->head].cycle <= avr->cycle) {
        avr_cycle_count_t delay = avr->cycle - enc->q[enc->head].cycle;
        if (delay > enc->max_delay_cycles) {
            enc->max_delay_cycles = delay;
        }
        enc->sum_delay_cycles += delay;
        uint8_t a = enc->q[enc->head].a;
        uint8_t b = enc->q[enc->head].b;
        enc->head = (enc->head + 1u) % PIL_ENC_QUEUE;
        if (enc->frozen) {
            continue;
        }
        if (a != enc->a) {
            enc->a = a;
            pil_pin_drive_port(enc->port_a, enc->pin_a.bit, a);
            avr_raise_irq(enc->irq + ENC_IRQ_OUT_A, a);
        }
        if (b != enc->b) {
            enc->b = b;
            pil_pin_drive_port(enc->port_b, enc->pin_b.bit, b);
            avr_raise_irq(enc->irq + ENC_IRQ_OUT_B, b);
        }
        enc->edges_out++;
    }
    if (enc->head == enc->tail) {
        return 0;
    }
    return enc->q[enc->head].cycle;
}

int pil_encoder_init(avr_t *avr, pil_encoder_t *enc, pil_pin_t pin_a, pil_pin_t pin_b, uint8_t a, uint8_t b)
{
    memset(enc, 0, sizeof(*enc));
    enc->avr = avr;
    enc->pin_a = pin_a;
    enc->pin_b = pin_b;
    enc->a = a;
    enc->b = b;
    enc->irq = avr_alloc_irq(&avr->irq_pool, 0, ENC_IRQ_COUNT, enc_irq_names);
    enc->port_a = pil_pin_port(avr, pin_a);
    enc->port_b = pil_pin_port(avr, pin_b);
    if (enc->port_a == NULL || enc->port_b == NULL) {
        return -1;
    }
    pil_pin_drive_port(enc->port_a, pin_a.bit, a);
    pil_pin_drive_port(enc->port_b, pin_b.bit, b);
    return 0;
}

void pil_encoder_push(pil_encoder_t *enc, avr_cycle_count_t cycle, uint8_t a, uint8_t b)
{
    uint32_t next = (enc->tail + 1u) % PIL_ENC_QUEUE;
    if (next == enc->head) {
        enc->edges_dropped++;
        return;
    }
    avr_cycle_count_t now = enc->avr->cycle;
    if (cycle <= now) {
        enc->edges_late++; /* applied at the next timer run; its delay counts from `cycle` */
    }
    int was_empty = (enc->head == enc->tail);
    enc->q[enc->tail].cycle = cycle;
    enc->q[enc->tail].a = a;
    enc->q[enc->tail].b = b;
    enc->tail = next;
    if (was_empty) {
        avr_cycle_timer_register(enc->avr, cycle > now ? cycle - now : 1, enc_timer, enc);
    }
}

void pil_encoder_freeze(pil_encoder_t *enc, int frozen)
{
    enc->frozen = frozen;
}
