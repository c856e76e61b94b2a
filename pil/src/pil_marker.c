/* pil_marker.c - see pil_marker.h. */
#include "pil_marker.h"

#include <string.h>

static void on_pin(struct avr_irq_t *irq, uint32_t value, void *param)
{
    pil_marker_t *m = param;
    (void)irq;
    avr_cycle_count_t now = m->avr->cycle;
    int high = (value & 1u) != 0;
    if (high && !m->high) {
        if (m->iterations == 0) {
            m->first_rise = now;
        } else {
            avr_cycle_count_t gap = now - m->last_rise;
            if (gap > m->max_gap_cycles) m->max_gap_cycles = gap;
            if (gap * 2u > m->period_cycles * 3u) m->missed_ticks++;
        }
        m->rise = now;
        m->last_rise = now;
    } else if (!high && m->high) {
        avr_cycle_count_t busy = now - m->rise;
        m->iterations++;
        m->busy_cycles += busy;
        if (busy > m->max_cycles) m->max_cycles = busy;
        if (m->iterations == 1 || busy < m->min_cycles) m->min_cycles = busy;
        if (busy > m->period_cycles) m->overruns++;
    }
    m->high = high;
}

int pil_marker_init(avr_t *avr, pil_marker_t *m, pil_pin_t pin, double tick_hz)
{
    memset(m, 0, sizeof(*m));
    m->avr = avr;
    m->period_cycles = (avr_cycle_count_t)((double)avr->frequency / tick_hz + 0.5);
    avr_irq_t *irq = pil_pin_irq(avr, pin);
    if (irq == NULL) return -1;
    avr_irq_register_notify(irq, on_pin, m);
    return 0;
}

double pil_marker_load_pct(const pil_marker_t *m, avr_cycle_count_t now)
{
    if (m->iterations == 0 || now <= m->first_rise) return 0.0;
    return 100.0 * (double)m->busy_cycles / (double)(now - m->first_rise);
}
