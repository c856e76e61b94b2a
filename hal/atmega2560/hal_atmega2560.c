/*
 * hal/atmega2560/hal_atmega2560.c - the HAL of the master board (ATmega2560 @ 16 MHz).
 *
 * Timer1: CTC at 100 Hz, the position-loop tick (flag polled: no interrupt cost).
 * USART0 host, USART1 slave 0, USART2 slave 1: interrupt-driven rings.
 * SPI: ADXRS450, one 32-bit frame per call, byte-by-byte in the SPI interrupt.
 */
#include <string.h>

#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/wdt.h>
#include <util/atomic.h>

#include "hal/hal.h"

#if F_CPU != HAL_F_CPU_HZ
#error "F_CPU must match HAL_F_CPU_HZ (hal/pins.h)"
#endif

#define TICK_OCR 2499u /* 16 MHz / 64 / 2500 = 100 Hz */
#define CS_BIT HAL_MST_GYRO_CS_BIT

void hal_init(void)
{
    /* SPI pins: CS (SS) high output, SCK/MOSI outputs, MISO input; LED PB7 output. */
    PORTB = (uint8_t)(1u << CS_BIT);
    DDRB = (uint8_t)((1u << CS_BIT) | (1u << HAL_MST_SPI_SCK_BIT) | (1u << HAL_MST_SPI_MOSI_BIT) |
                     (1u << HAL_MST_LED_BIT));
    PORTA = 0;
    DDRA = (uint8_t)((1u << HAL_MST_MARK_LOOP_BIT) | (1u << HAL_MST_MARK_ODOM_BIT) | (1u << HAL_MST_MARK_POSCTL_BIT));
    /* SPI master, mode 0, MSB first, fosc/16 = 1 MHz, interrupt on completion. */
    SPCR = (uint8_t)((1u << SPIE) | (1u << SPE) | (1u << MSTR) | (1u << SPR0));
    (void)SPSR;
    (void)SPDR;
}

void hal_irq_enable(void) { sei(); }

void hal_wdt_start(void) { wdt_enable(WDTO_60MS); }

void hal_wdt_kick(void) { wdt_reset(); }

/* ---- tick: Timer1 CTC (mode 4), prescaler 64 ---- */

void hal_tick_start(void)
{
    TCCR1A = 0;
    TCNT1 = 0;
    OCR1A = TICK_OCR;
    TCCR1B = (uint8_t)((1u << WGM12) | (1u << CS11) | (1u << CS10));
    TIFR1 = (uint8_t)(1u << OCF1A);
}

uint16_t __attribute__((noinline)) hal_tick_wait(void)
{
    uint16_t spins = 0;
    while (!(TIFR1 & (1u << OCF1A))) {
        if (spins != UINT16_MAX) {
            spins++;
        }
    }
    TIFR1 = (uint8_t)(1u << OCF1A);
    return spins;
}

bool hal_tick_overrun(void) { return (TIFR1 & (1u << OCF1A)) != 0; }

uint16_t hal_tick_elapsed(void)
{
    uint16_t t;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { t = TCNT1; }
    return t;
}

uint16_t hal_tick_period(void) { return TICK_OCR + 1u; }

/* ---- markers ---- */

/* hal_mark: inline in hal/hal.h */

void hal_led(bool on)
{
    if (on) {
        PORTB |= (uint8_t)(1u << HAL_MST_LED_BIT);
    } else {
        PORTB &= (uint8_t)~(1u << HAL_MST_LED_BIT);
    }
}

/* ---- UARTs 0..2 ---- */

#define RX_SIZE 128u /* powers of two: one 10 ms tick of bytes at 115200 fits */
#define TX_SIZE 128u
typedef struct ring {
    volatile uint8_t rx[RX_SIZE], tx[TX_SIZE];
    volatile uint8_t rx_head, rx_tail, tx_head, tx_tail;
    uint8_t tx_claim; /* bytes of the open zero-copy claim (hal_uart_tx_claim), 0 = none */
    volatile uint16_t rx_errors;
} ring_t;
static ring_t uart[3];
/* &uart[n] from a table: a ring is 263 bytes, and avr-gcc rematerialises n x 263 (three MULs)
 * after every critical section otherwise */
static ring_t *const uart_ring[3] = {&uart[0], &uart[1], &uart[2]};

/* Register block of USARTn: UCSRnA, UCSRnB, UCSRnC, (reserved), UBRRnL, UBRRnH, UDRn. */
static volatile uint8_t *const ucsra[3] = {&UCSR0A, &UCSR1A, &UCSR2A};

#define R_A(n) (ucsra[n][0])
#define R_B(n) (ucsra[n][1])
#define R_C(n) (ucsra[n][2])
#define R_UBRRL(n) (ucsra[n][4])
#define R_UBRRH(n) (ucsra[n][5])
#define R_UDR(n) (ucsra[n][6])

void hal_uart_init(uint8_t port, uint32_t baud)
{
    if (port > 2) {
        return;
    }
    uint16_t ubrr = (uint16_t)((F_CPU / 8u + baud / 2u) / baud - 1u); /* U2X = 1 */
    ring_t *r = &uart[port];
    r->rx_head = r->rx_tail = r->tx_head = r->tx_tail = 0;
    r->tx_claim = 0;
    r->rx_errors = 0;
    R_A(port) = (uint8_t)(1u << U2X0);
    R_C(port) = (uint8_t)((1u << UCSZ01) | (1u << UCSZ00)); /* 8N1 */
    R_UBRRH(port) = (uint8_t)(ubrr >> 8);
    R_UBRRL(port) = (uint8_t)ubrr;
    R_B(port) = (uint8_t)((1u << RXCIE0) | (1u << RXEN0) | (1u << TXEN0));
}

static inline void rx_isr(uint8_t n)
{
    ring_t *r = &uart[n];
    uint8_t status = R_A(n);
    uint8_t byte = R_UDR(n);
    uint8_t next = (uint8_t)((r->rx_head + 1u) & (RX_SIZE - 1u));
    if ((status & ((1u << FE0) | (1u << DOR0))) || next == r->rx_tail) {
        r->rx_errors++;
        return;
    }
    r->rx[r->rx_head] = byte;
    r->rx_head = next;
}

static inline void udre_isr(uint8_t n)
{
    ring_t *r = &uart[n];
    if (r->tx_tail == r->tx_head) {
        R_B(n) &= (uint8_t)~(1u << UDRIE0);
        return;
    }
    R_UDR(n) = r->tx[r->tx_tail];
    r->tx_tail = (uint8_t)((r->tx_tail + 1u) & (TX_SIZE - 1u));
}

ISR(USART0_RX_vect) { rx_isr(0); }
ISR(USART1_RX_vect) { rx_isr(1); }
ISR(USART2_RX_vect) { rx_isr(2); }
ISR(USART0_UDRE_vect) { udre_isr(0); }
ISR(USART1_UDRE_vect) { udre_isr(1); }
ISR(USART2_UDRE_vect) { udre_isr(2); }

bool hal_uart_write(uint8_t port, const uint8_t *data, uint8_t len)
{
    if (port > 2) {
        return false;
    }
    ring_t *r = &uart[port];
    uint8_t used = (uint8_t)((r->tx_head - r->tx_tail) & (TX_SIZE - 1u));
    if ((uint16_t)used + len > TX_SIZE - 1u) {
        return false;
    }
    /* at most two block copies (the ring's end, then its start): ~5 cycles a byte with memcpy
     * against ~20 for the byte loop. The ISR reads only between tail and head, and head moves
     * after the copies (memcpy is a call: its stores are done before the volatile store). */
    const uint8_t head = r->tx_head;
    uint8_t first = (uint8_t)(TX_SIZE - head);
    if (first > len) {
        first = len;
    }
    memcpy((uint8_t *)&r->tx[head], data, first);
    if (len > first) {
        memcpy((uint8_t *)&r->tx[0], data + first, (uint8_t)(len - first));
    }
    r->tx_head = (uint8_t)((head + len) & (TX_SIZE - 1u));
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { R_B(port) |= (uint8_t)(1u << UDRIE0); }
    return true;
}

uint8_t *hal_uart_tx_claim(uint8_t port, uint8_t len)
{
    if (port > 2 || len == 0) {
        return NULL;
    }
    ring_t *const r = uart_ring[port];
    uint8_t head, tail;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
    {
        /* empty: restart at byte 0 (the ISR compares tail and head only, both reset together) */
        if (r->tx_head == r->tx_tail) {
            r->tx_head = r->tx_tail = 0;
        }
        head = r->tx_head;
        tail = r->tx_tail; /* the ISR only moves it on: the room below is a lower bound */
    }
    /* free run from head: up to tail - 1, or to the ring's end (leaving one slot when tail = 0:
     * a full ring must not look empty) */
    const uint8_t room = tail > head ? (uint8_t)(tail - head - 1u) : (uint8_t)(TX_SIZE - head - (tail == 0 ? 1u : 0u));
    if (room < len) {
        r->tx_claim = 0;
        return NULL;
    }
    r->tx_claim = len;
    return (uint8_t *)&r->tx[head];
}

void hal_uart_tx_finish(uint8_t port, uint8_t n)
{
    if (port > 2) {
        return;
    }
    ring_t *const r = uart_ring[port];
    if (n > r->tx_claim) {
        n = r->tx_claim;
    }
    r->tx_claim = 0;
    if (n == 0) {
        return;
    }
    __asm__ __volatile__("" ::: "memory"); /* the caller's stores into the ring before head moves */
    r->tx_head = (uint8_t)((r->tx_head + n) & (TX_SIZE - 1u));
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { R_B(port) |= (uint8_t)(1u << UDRIE0); }
}

int16_t hal_uart_getc(uint8_t port)
{
    if (port > 2) {
        return -1;
    }
    ring_t *r = &uart[port];
    if (r->rx_tail == r->rx_head) {
        return -1;
    }
    uint8_t byte = r->rx[r->rx_tail];
    r->rx_tail = (uint8_t)((r->rx_tail + 1u) & (RX_SIZE - 1u));
    return byte;
}

uint16_t hal_uart_rx_errors(uint8_t port)
{
    uint16_t n = 0;
    if (port <= 2) {
        ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { n = uart[port].rx_errors; }
    }
    return n;
}

/* ---- SPI: one 32-bit frame ---- */

static volatile uint8_t spi_tx[4], spi_rx[4];
static volatile uint8_t spi_pos;   /* bytes done in the current frame */
static volatile uint8_t spi_state; /* 0 idle, 1 running, 2 done (not yet polled) */

ISR(SPI_STC_vect)
{
    uint8_t pos = spi_pos;
    spi_rx[pos] = SPDR;
    pos++;
    spi_pos = pos;
    if (pos < 4u) {
        SPDR = spi_tx[pos];
    } else {
        PORTB |= (uint8_t)(1u << CS_BIT);
        spi_state = 2;
    }
}

bool hal_spi_start32(uint32_t tx)
{
    if (spi_state == 1) {
        return false;
    }
    spi_tx[0] = (uint8_t)(tx >> 24);
    spi_tx[1] = (uint8_t)(tx >> 16);
    spi_tx[2] = (uint8_t)(tx >> 8);
    spi_tx[3] = (uint8_t)tx;
    spi_pos = 0;
    spi_state = 1;
    PORTB &= (uint8_t)~(1u << CS_BIT);
    SPDR = spi_tx[0];
    return true;
}

bool hal_spi_poll32(uint32_t *rx)
{
    if (spi_state != 2) {
        return false;
    }
    *rx = ((uint32_t)spi_rx[0] << 24) | ((uint32_t)spi_rx[1] << 16) | ((uint32_t)spi_rx[2] << 8) | spi_rx[3];
    spi_state = 0;
    return true;
}
