/*
 * pil_host.h - the far end of the master's host USART (USART0): a pseudo-terminal, a script of
 * timed host bytes, or nothing; every byte the master sends is logged with its time.
 *
 * Bytes towards the master are fed one per frame time of the master's USART, only while its
 * receive FIFO has room, as a real serial port would deliver them (pil_uart_port.h).
 * Script file: one line per message, "<t_s> <hex bytes>", e.g. "0.5 02a1b2c300"; lines in time
 * order, '#' starts a comment.
 * Log file: one line per run of bytes the master sent within one poll period, "<t_s> <hex>".
 */
#ifndef PIL_HOST_H
#define PIL_HOST_H

#include <stdint.h>
#include <stdio.h>
#include "sim_avr.h"
#include "avr_uart.h"
#include "pil_uart_port.h"

enum { PIL_HOST_BUF = 65536, PIL_HOST_SCRIPT_MAX = 4096 };

typedef struct pil_host_msg {
    double t_s;
    uint32_t offset, len;     /* into the script byte pool */
} pil_host_msg_t;

typedef struct pil_host {
    avr_t *avr;
    char uart;
    pil_uart_port_t port;     /* the USART's far end: pacing towards the master, bytes from it */
    /* from the master */
    uint8_t rx[PIL_HOST_BUF];
    uint32_t rx_len;
    /* pty */
    int pty_master_fd, pty_slave_fd;
    char pty_path[128];
    /* script */
    pil_host_msg_t *msgs;
    uint32_t msg_count, msg_next;
    uint8_t *pool;
    /* log */
    FILE *log;
    /* fault: each byte in either direction corrupted (one bit flipped) with this probability */
    double corrupt_rate;
    uint64_t rng;
    uint64_t bytes_to_master, bytes_from_master, bytes_lost, bytes_corrupted;
} pil_host_t;

/* Attach to USART `uart` of the chip. pty: open a pseudo-terminal (its path in h->pty_path);
 * script_path / log_path may be NULL. 0 on success, -1 with a message on stderr otherwise. */
int pil_host_init(pil_host_t *h, avr_t *avr, char uart, int pty, const char *script_path, const char *log_path);

/* Exchange bytes with the outside at simulated time t_s: queue due script messages, read the pty,
 * write what the master sent to the pty and the log. Call every few hundred microseconds. */
void pil_host_poll(pil_host_t *h, double t_s);

void pil_host_close(pil_host_t *h);

#endif
