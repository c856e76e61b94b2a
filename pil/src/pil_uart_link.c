/* pil_uart_link.c - serial cable between two USARTs; see pil_uart_link.h. */
#include "pil_uart_link.h"

#include <string.h>

#include "sim_io.h"

static uint64_t splitmix64(uint64_t *s)
{
    uint64_t z = (*s += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

static double uniform01(uint64_t *s)
{
    return (double)(splitmix64(s) >> 11) * (1.0 / 9007199254740992.0);
}

avr_uart_t *pil_uart_find(avr_t *avr, char name)
{
    for (avr_io_t *io = avr->io_port; io != NULL; io = io->next) {
        if (io->kind != NULL && strcmp(io->kind, "uart") == 0 && ((avr_uart_t *)io)->name == name) {
            return (avr_uart_t *)io;
        }
    }
    return NULL;
}

avr_cycle_count_t pil_uart_cycles_per_bit(avr_t *avr, const avr_uart_t *u)
{
    uint32_t ubrr = avr_regbit_get(avr, u->ubrrl);
    /* ATmega32: UBRRH and UCSRC share one address and simavr cannot tell them apart (no URSEL);
     * the project's firmware writes UBRRH = 0, so only UBRRL counts there. */
    if (strcmp(avr->mmcu, "atmega32") != 0) {
        ubrr |= (uint32_t)avr_regbit_get(avr, u->ubrrh) << 8;
    }
    avr_cycle_count_t per_bit = (avr_cycle_count_t)(ubrr + 1u) * 8u;
    if (!avr_regbit_get(avr, u->u2x)) {
        per_bit *= 2u;
    }
    return per_bit;
}

void pil_uart_fix_timing(avr_t *avr, char name)
{
    avr_uart_t *u = pil_uart_find(avr, name);
    if (u == NULL) {
        return;
    }
    uint32_t stop_bits = 1u + (avr_regbit_get(avr, u->usbs) ? 1u : 0u);
    if (strcmp(avr->mmcu, "atmega32") == 0) {
        stop_bits = 1u; /* USBS lives in the shared UCSRC/UBRRH address too */
    }
    u->cycles_per_byte = pil_uart_cycles_per_bit(avr, u) * (1u + 8u + stop_bits);
}

void pil_uart_link_fix_timing(pil_uart_link_t *l)
{
    for (int d = 0; d < 2; d++) {
        avr_uart_t *u = l->dir[d].from_uart;
        avr_t *avr = l->dir[d].from;
        uint32_t stop_bits = 1u + ((strcmp(avr->mmcu, "atmega32") != 0 && avr_regbit_get(avr, u->usbs)) ? 1u : 0u);
        u->cycles_per_byte = pil_uart_cycles_per_bit(avr, u) * (1u + 8u + stop_bits);
    }
}

static void monitor_sent(pil_proto_monitor_t *m, uint8_t b)
{
    mn_proto_msg_t msg;
    if (mn_proto_decoder_push(&m->sent_dec, b, &msg) == MN_PROTO_MSG) {
        m->sent[m->sent_count % PIL_MON_HISTORY] = msg;
        if (msg.type == MN_MSG_SLAVE_STATUS) {
            for (int bit = 0; bit < 8; bit++) {
                if (msg.u.status.faults & (1u << bit)) {
                    m->status_fault_bits[bit]++;
                }
            }
        }
        m->sent_count++;
        m->frames_sent++;
    }
}

static void monitor_received(pil_proto_monitor_t *m, uint8_t b)
{
    mn_proto_msg_t msg;
    memset(&msg, 0, sizeof msg);
    mn_proto_result_t r = mn_proto_decoder_push(&m->recv_dec, b, &msg);
    if (r == MN_PROTO_NEED_MORE) {
        return;
    }
    if (r != MN_PROTO_MSG) {
        m->frames_rejected++;
        return;
    }
    m->frames_received++;
    uint32_t n = m->sent_count < PIL_MON_HISTORY ? m->sent_count : PIL_MON_HISTORY;
    for (uint32_t i = 0; i < n; i++) {
        const mn_proto_msg_t *s = &m->sent[(m->sent_count - 1u - i) % PIL_MON_HISTORY];
        if (s->type == msg.type && s->seq == msg.seq) {
            /* same message iff it encodes to the same bytes (the parser fills only the type's own
             * union member, so the structs themselves are not comparable) */
            uint8_t ea[MN_PROTO_MAX_ENCODED], eb[MN_PROTO_MAX_ENCODED];
            size_t na = 0, nb = 0;
            if (mn_proto_encode(s, ea, sizeof ea, &na) == MN_OK && mn_proto_encode(&msg, eb, sizeof eb, &nb) == MN_OK &&
                na == nb && memcmp(ea, eb, na) == 0) {
                return;
            }
            break;
        }
    }
    m->frames_altered++;
}

static void on_output(struct avr_irq_t *irq, uint32_t value, void *param)
{
    pil_uart_dir_t *d = param;
    (void)irq;
    uint16_t byte = (uint16_t)(value & 0xFFu);
    d->bytes++;
    monitor_sent(&d->mon, (uint8_t)byte);
    if (d->silenced) {
        d->dropped++;
        return;
    }
    if (d->corrupt_rate > 0.0 && uniform01(&d->link->rng) < d->corrupt_rate) {
        byte ^= (uint16_t)(1u << (splitmix64(&d->link->rng) & 7u));
        d->corrupted++;
    }
    avr_cycle_count_t tx = pil_uart_cycles_per_bit(d->from, d->from_uart);
    avr_cycle_count_t rx = pil_uart_cycles_per_bit(d->to, d->to_uart);
    avr_cycle_count_t diff = tx > rx ? tx - rx : rx - tx;
    if (diff * 100u > rx * 3u) {
        byte = (uint16_t)((byte * 0x9Du) & 0xFFu) | UART_INPUT_FE;
        d->baud_mismatch++;
    }
    if (d->to_xoff) {
        d->overruns++;
        return;
    }
    monitor_received(&d->mon, (uint8_t)byte);
    avr_raise_irq(d->to_input, byte);
}

static void on_xon(struct avr_irq_t *irq, uint32_t value, void *param)
{
    pil_uart_dir_t *d = param;
    (void)irq;
    (void)value;
    d->to_xoff = 0;
}

static void on_xoff(struct avr_irq_t *irq, uint32_t value, void *param)
{
    pil_uart_dir_t *d = param;
    (void)irq;
    d->to_xoff = value != 0;
}

static int connect_dir(pil_uart_dir_t *d, pil_uart_link_t *l, avr_t *from, char uf, avr_t *to, char ut)
{
    memset(d, 0, sizeof(*d));
    mn_proto_decoder_init(&d->mon.sent_dec);
    mn_proto_decoder_init(&d->mon.recv_dec);
    d->link = l;
    d->from = from;
    d->to = to;
    d->from_uart = pil_uart_find(from, uf);
    d->to_uart = pil_uart_find(to, ut);
    avr_irq_t *out = avr_io_getirq(from, AVR_IOCTL_UART_GETIRQ(uf), UART_IRQ_OUTPUT);
    d->to_input = avr_io_getirq(to, AVR_IOCTL_UART_GETIRQ(ut), UART_IRQ_INPUT);
    avr_irq_t *xon = avr_io_getirq(to, AVR_IOCTL_UART_GETIRQ(ut), UART_IRQ_OUT_XON);
    avr_irq_t *xoff = avr_io_getirq(to, AVR_IOCTL_UART_GETIRQ(ut), UART_IRQ_OUT_XOFF);
    if (!d->from_uart || !d->to_uart || !out || !d->to_input || !xon || !xoff) {
        return -1;
    }
    avr_irq_register_notify(out, on_output, d);
    avr_irq_register_notify(xon, on_xon, d);
    avr_irq_register_notify(xoff, on_xoff, d);
    return 0;
}

int pil_uart_link_init(pil_uart_link_t *l, const char *name, avr_t *a, char ua, avr_t *b, char ub, uint64_t seed)
{
    l->name = name;
    l->rng = seed ^ 0xA5A5A5A5DEADBEEFull;
    pil_uart_quiet(a, ua);
    pil_uart_quiet(b, ub);
    if (connect_dir(&l->dir[0], l, a, ua, b, ub) != 0 || connect_dir(&l->dir[1], l, b, ub, a, ua) != 0) {
        return -1;
    }
    return 0;
}
