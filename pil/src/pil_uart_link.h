/*
 * pil_uart_link.h - a serial cable between two simulated USARTs (simavr part), with faults.
 *
 * Each byte the sender's USART shifts out (UART_IRQ_OUTPUT, raised when the firmware writes UDR;
 * simavr paces the sender at one frame per byte) is handed to the receiver's UART_IRQ_INPUT at
 * that cycle; simavr's receiver raises RXC one frame time later, so a byte takes one frame
 * (11 bit times at the receiver's configured rate) from UDR write to RXC, as on the wire.
 * If the two ends are configured for bit rates more than 3 % apart the receiver would sample
 * garbage: the byte is delivered with the framing-error flag and its bits scrambled.
 *
 * Frame time: simavr 1.6 counts every frame as start + data + parity + stop bits (11 bits for
 * 8N1, docs/pil.md), and on the ATmega32, whose UBRRH shares its address with UCSRC, the
 * data-bit count it derives is whatever UBRRH last held (5 bits after "UBRRH = 0", so 8 bit
 * times per frame). pil_uart_fix_timing() replaces simavr's cycles_per_byte by the real 8N1 /
 * 8N2 frame (1 + 8 + stop bits; parity is not used by this project) from the bit period in UBRR
 * and U2X; call it after the firmware may have changed the baud registers (the harness calls it
 * every plant step, it is a few loads).
 * A byte arriving while the receiver's FIFO is full is lost (counted as overrun).
 *
 * Faults per direction: silenced (nothing arrives: a cut wire) and a byte corruption probability
 * (one random bit flipped, deterministic from the seed).
 */
#ifndef PIL_UART_LINK_H
#define PIL_UART_LINK_H

#include <stdint.h>
#include "sim_avr.h"
#include "avr_uart.h"
#include "mecanav/protocol.h"
#include "pil_chip.h" /* pil_uart_quiet */

typedef struct pil_uart_link pil_uart_link_t;

/* Protocol monitor of one direction: decodes (with the core's decoder) what the sender put on
 * the wire and, separately, what reached the receiver after the faults. A received message that
 * decodes but differs from every sent message with its sequence number and type is "altered":
 * a corrupted frame the receiver's decoder would have accepted. */
enum { PIL_MON_HISTORY = 32 };
typedef struct pil_proto_monitor {
    mn_proto_decoder_t sent_dec, recv_dec;
    mn_proto_msg_t sent[PIL_MON_HISTORY];
    uint32_t sent_count;
    uint64_t frames_sent, frames_received, frames_rejected, frames_altered;
    uint64_t status_fault_bits[8];  /* slave status frames sent with each MN_FAULT_* bit set */
} pil_proto_monitor_t;

typedef struct pil_uart_dir {
    pil_uart_link_t *link;
    avr_t *from, *to;
    avr_uart_t *from_uart, *to_uart;
    avr_irq_t *to_input;
    int to_xoff;                /* receiver FIFO full */
    int silenced;
    double corrupt_rate;        /* probability per byte */
    uint64_t bytes, corrupted, dropped, overruns, baud_mismatch;
    pil_proto_monitor_t mon;
} pil_uart_dir_t;

struct pil_uart_link {
    const char *name;
    pil_uart_dir_t dir[2];      /* [0]: a -> b, [1]: b -> a */
    uint64_t rng;
};

/* Connect USART ua of chip a with USART ub of chip b ('0'..'3'); 0 on success. */
int pil_uart_link_init(pil_uart_link_t *l, const char *name, avr_t *a, char ua, avr_t *b, char ub, uint64_t seed);

/* Find a chip's USART by name ('0'..'3'); NULL if it has none. */
avr_uart_t *pil_uart_find(avr_t *avr, char name);

/* Real frame time, see above; also used for the bit-rate comparison. */
void pil_uart_fix_timing(avr_t *avr, char name);
void pil_uart_link_fix_timing(pil_uart_link_t *l);
/* Cycles per bit the USART is configured for. */
avr_cycle_count_t pil_uart_cycles_per_bit(avr_t *avr, const avr_uart_t *u);

#endif
