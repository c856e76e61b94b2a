/*
 * uart.c - byte-timed model of one direction of a UART line (see mecanav/sil.h).
 *
 * A frame of n bytes occupies the line for n * 11 bit times (start, 8 data, parity slot, stop,
 * as simavr counts them) at the configured baud; frames queue behind each other. Time is in
 * integer ticks so that a run is exactly repeatable.
 */
#include <string.h>

#include "mecanav/sil.h"

uint64_t mns_uart_frame_ticks(uint32_t baud, uint32_t tick_hz, uint16_t len)
{
    if (baud == 0) {
        return 0;
    }
    uint64_t num = (uint64_t)len * MNS_UART_BITS_PER_BYTE * (uint64_t)tick_hz;
    return (num + baud - 1) / baud; /* ceil: the last bit ends inside that tick */
}

mn_status_t mns_uart_init(mns_uart_t *uart, uint32_t baud, uint32_t tick_hz)
{
    if (uart == NULL) {
        return MN_ERR_NULL;
    }
    if (baud == 0 || tick_hz == 0) {
        return MN_ERR_RANGE;
    }
    memset(uart, 0, sizeof *uart);
    uart->baud = baud;
    uart->tick_hz = tick_hz;
    return MN_OK;
}

mn_status_t mns_uart_send(mns_uart_t *uart, uint64_t now_tick, const uint8_t *bytes, uint16_t len)
{
    if (uart == NULL || bytes == NULL) {
        return MN_ERR_NULL;
    }
    if (len == 0 || len > MNS_FRAME_MAX_BYTES) {
        return MN_ERR_RANGE;
    }
    if (uart->count >= MNS_UART_QUEUE) {
        uart->frames_dropped++;
        return MN_ERR_OVERFLOW;
    }
    mns_uart_frame_t *f = &uart->queue[(uart->head + uart->count) % MNS_UART_QUEUE];
    memcpy(f->bytes, bytes, len);
    f->len = len;
    f->sent_tick = now_tick;
    uint64_t start = uart->line_free_tick > now_tick ? uart->line_free_tick : now_tick;
    f->arrive_tick = start + mns_uart_frame_ticks(uart->baud, uart->tick_hz, len);
    uart->line_free_tick = f->arrive_tick;
    uart->count++;
    uart->frames_sent++;
    uart->bytes_sent += len;
    return MN_OK;
}

bool mns_uart_receive(mns_uart_t *uart, uint64_t now_tick, uint8_t *bytes, uint16_t cap, uint16_t *len)
{
    if (uart == NULL || bytes == NULL || len == NULL || uart->count == 0) {
        return false;
    }
    mns_uart_frame_t *f = &uart->queue[uart->head];
    if (f->arrive_tick > now_tick || f->sent_tick >= now_tick || f->len > cap) {
        return false;
    }
    memcpy(bytes, f->bytes, f->len);
    *len = f->len;
    uart->head = (uint8_t)((uart->head + 1) % MNS_UART_QUEUE);
    uart->count--;
    return true;
}
