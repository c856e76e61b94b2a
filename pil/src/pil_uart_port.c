/* pil_uart_port.c - the harness's end of a USART; see pil_uart_port.h. */
#include "pil_uart_port.h"

#include <string.h>

#include "pil_uart_link.h"
#include "sim_io.h"

static avr_cycle_count_t pump(avr_t *avr, avr_cycle_count_t when, void *param)
{
    pil_uart_port_t *p = param;
    (void)avr;
    if (p->tx_head == p->tx_tail) {
        p->pump_running = 0;
        return 0;
    }
    if (!p->xoff) {
        uint8_t b = p->tx[p->tx_head];
        p->tx_head = (p->tx_head + 1u) % PIL_PORT_BUF;
        if (p->silenced) {
            p->bytes_dropped++;
        } else {
            if (p->to_chip != NULL) {
                b = p->to_chip(p->ctx, b);
            }
            p->last_delivery_cycle = when;
            p->bytes_to_chip++;
            avr_raise_irq(p->input, b);
        }
    }
    avr_uart_t *u = pil_uart_find(p->avr, p->uart);
    return when + (u ? u->cycles_per_byte : 1600u);
}

void pil_uart_port_send(pil_uart_port_t *p, const uint8_t *b, uint32_t n)
{
    for (uint32_t i = 0; i < n; i++) {
        uint32_t next = (p->tx_tail + 1u) % PIL_PORT_BUF;
        if (next == p->tx_head) {
            p->bytes_lost++;
            continue;
        }
        p->tx[p->tx_tail] = b[i];
        p->tx_tail = next;
    }
    if (!p->pump_running && p->tx_head != p->tx_tail) {
        p->pump_running = 1;
        avr_cycle_timer_register(p->avr, 1, pump, p);
    }
}

static void on_output(struct avr_irq_t *irq, uint32_t value, void *param)
{
    pil_uart_port_t *p = param;
    (void)irq;
    p->bytes_from_chip++;
    if (p->on_byte != NULL) {
        p->on_byte(p->ctx, (uint8_t)value);
    }
}

static void on_xon(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)value;
    ((pil_uart_port_t *)param)->xoff = 0;
}

static void on_xoff(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    ((pil_uart_port_t *)param)->xoff = value != 0;
}

int pil_uart_port_init(pil_uart_port_t *p, avr_t *avr, char uart, void (*on_byte)(void *ctx, uint8_t byte),
                       void *ctx)
{
    memset(p, 0, sizeof(*p));
    p->avr = avr;
    p->uart = uart;
    p->on_byte = on_byte;
    p->ctx = ctx;
    pil_uart_quiet(avr, uart);
    p->input = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ(uart), UART_IRQ_INPUT);
    avr_irq_t *out = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ(uart), UART_IRQ_OUTPUT);
    avr_irq_t *xon = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ(uart), UART_IRQ_OUT_XON);
    avr_irq_t *xoff = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ(uart), UART_IRQ_OUT_XOFF);
    if (p->input == NULL || out == NULL || xon == NULL || xoff == NULL || pil_uart_find(avr, uart) == NULL) {
        return -1;
    }
    avr_irq_register_notify(out, on_output, p);
    avr_irq_register_notify(xon, on_xon, p);
    avr_irq_register_notify(xoff, on_xoff, p);
    return 0;
}
