/*
 * pil_uart_port.h - the far end of one simulated USART held by the harness itself (simavr part):
 * what a host PC, or a stand-in for another board, sees on the serial cable.
 *
 * Towards the chip: bytes queued with pil_uart_port_send() are handed to the USART's
 * UART_IRQ_INPUT one per frame time of that USART (its cycles_per_byte, a cycle timer on the
 * chip), only while its receive FIFO has room (XOFF), as a serial port would deliver them;
 * simavr raises RXC one frame time after a byte is handed over, so a queued byte reaches RXC one
 * frame after the previous one, as on the wire (pil_uart_link.h says the same for chip to chip).
 * From the chip: every byte the USART shifts out (UART_IRQ_OUTPUT, at the UDR write; simavr paces
 * the sender at one frame per byte) is given to on_byte at that cycle.
 * Faults: silenced (bytes towards the chip are dropped: a cut wire) and an optional filter applied
 * to each byte as it is handed to the chip (pil_host uses it to corrupt bytes).
 */
#ifndef PIL_UART_PORT_H
#define PIL_UART_PORT_H

#include <stdint.h>
#include "sim_avr.h"
#include "avr_uart.h"

enum { PIL_PORT_BUF = 65536 };

typedef struct pil_uart_port {
    avr_t *avr;
    char uart;
    avr_irq_t *input;
    int xoff;
    uint8_t tx[PIL_PORT_BUF];
    uint32_t tx_head, tx_tail;
    int pump_running;
    int silenced;
    void (*on_byte)(void *ctx, uint8_t byte);       /* byte from the chip, or NULL */
    uint8_t (*to_chip)(void *ctx, uint8_t byte);    /* filter towards the chip, or NULL */
    void *ctx;
    avr_cycle_count_t last_delivery_cycle;          /* chip cycle the last byte was handed over */
    uint64_t bytes_to_chip, bytes_from_chip, bytes_lost, bytes_dropped;
} pil_uart_port_t;

/* Attach to USART `uart` ('0'..'3') of the chip; 0 on success, -1 if the chip has no such USART. */
int pil_uart_port_init(pil_uart_port_t *p, avr_t *avr, char uart, void (*on_byte)(void *ctx, uint8_t byte),
                       void *ctx);

/* Queue n bytes towards the chip; a byte that does not fit is lost (counted). */
void pil_uart_port_send(pil_uart_port_t *p, const uint8_t *b, uint32_t n);

#endif
