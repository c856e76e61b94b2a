/*
 * test_master.c - ATmega2560 test firmware for the PIL harness's own tests (not the product
 * firmware): exercises the master wiring of hal/pins.h.
 *
 * - 100 Hz tick (Timer1 CTC, prescaler 64, OCR1A = 2499), PA0 marker high during the tick's work.
 * - Each tick: one ADXRS450 frame on SPI (CS = PB0, command 0x20000003 for the first 4 frames,
 *   then 0x20000000 with odd parity), one 'S' command to each slave (USART1, USART2; duties from the
 *   host), and one telemetry frame to the host (USART0, 115200, U2X):
 *   'T', tick (uint16), gyro response (uint32 BE as received), gyro parity ok (uint8),
 *   4 x count (int32 LE, FL FR RL RR, the latest slave replies), slave reply sequence x2 (uint8).
 * - Host command: 'D', 4 x int16 LE duties (FL FR RL RR, counts of 800).
 */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <stdint.h>

#include "hal/pins.h"

static volatile uint8_t rx1[10], rx2[10], n1, n2;
static volatile int32_t counts[4];
static volatile uint8_t seq[2];
static volatile int16_t duty[4];
static volatile uint8_t hbuf[9], hn;

static void put0(uint8_t c) { while (!(UCSR0A & (1 << UDRE0))) {} UDR0 = c; }
static void put1(uint8_t c) { while (!(UCSR1A & (1 << UDRE1))) {} UDR1 = c; }
static void put2(uint8_t c) { while (!(UCSR2A & (1 << UDRE2))) {} UDR2 = c; }

static void slave_byte(volatile uint8_t *rx, volatile uint8_t *n, uint8_t c, uint8_t s)
{
    if (*n == 0 && c != 'C') return;
    rx[(*n)++] = c;
    if (*n == 10) {
        *n = 0;
        counts[2 * s] = (int32_t)((uint32_t)rx[1] | (uint32_t)rx[2] << 8 | (uint32_t)rx[3] << 16 | (uint32_t)rx[4] << 24);
        counts[2 * s + 1] = (int32_t)((uint32_t)rx[5] | (uint32_t)rx[6] << 8 | (uint32_t)rx[7] << 16 | (uint32_t)rx[8] << 24);
        seq[s] = rx[9];
    }
}

ISR(USART1_RX_vect) { slave_byte(rx1, &n1, UDR1, 0); }
ISR(USART2_RX_vect) { slave_byte(rx2, &n2, UDR2, 1); }
ISR(USART0_RX_vect)
{
    uint8_t c = UDR0;
    if (hn == 0 && c != 'D') return;
    hbuf[hn++] = c;
    if (hn == 9) {
        hn = 0;
        for (uint8_t i = 0; i < 4; i++) duty[i] = (int16_t)(hbuf[1 + 2 * i] | (uint16_t)hbuf[2 + 2 * i] << 8);
    }
}

static uint8_t parity_odd(uint32_t x)
{
    x ^= x >> 16; x ^= x >> 8; x ^= x >> 4; x ^= x >> 2; x ^= x >> 1;
    return (uint8_t)(x & 1u);
}

static uint32_t gyro_frame(uint32_t cmd)
{
    uint32_t r = 0;
    PORTB &= (uint8_t)~(1u << HAL_MST_GYRO_CS_BIT);
    for (int8_t i = 3; i >= 0; i--) {
        SPDR = (uint8_t)(cmd >> (8 * i));
        while (!(SPSR & (1 << SPIF))) {}
        r = (r << 8) | SPDR;
    }
    PORTB |= (1u << HAL_MST_GYRO_CS_BIT);
    return r;
}

int main(void)
{
    DDRA = (1 << HAL_MST_MARK_LOOP_BIT);
    DDRB = (1 << HAL_MST_GYRO_CS_BIT) | (1 << HAL_MST_SPI_SCK_BIT) | (1 << HAL_MST_SPI_MOSI_BIT) | (1 << HAL_MST_LED_BIT);
    PORTB = (1 << HAL_MST_GYRO_CS_BIT);
    SPCR = (1 << SPE) | (1 << MSTR) | (1 << SPR0); /* F_CPU/16, mode 0 */
    UCSR0A = (1 << U2X0);
    UBRR0 = 16;
    UCSR0B = (1 << RXEN0) | (1 << TXEN0) | (1 << RXCIE0);
    UCSR0C = (1 << UCSZ01) | (1 << UCSZ00);
    UBRR1 = 3;
    UCSR1B = (1 << RXEN1) | (1 << TXEN1) | (1 << RXCIE1);
    UCSR1C = (1 << UCSZ11) | (1 << UCSZ10);
    UBRR2 = 3;
    UCSR2B = (1 << RXEN2) | (1 << TXEN2) | (1 << RXCIE2);
    UCSR2C = (1 << UCSZ21) | (1 << UCSZ20);
    OCR1A = 2499;
    TCCR1B = (1 << WGM12) | (1 << CS11) | (1 << CS10);
    sei();
    uint16_t tick = 0;
    for (;;) {
        if (!(TIFR1 & (1 << OCF1A))) continue;
        TIFR1 = (1 << OCF1A);
        PORTA |= (1u << HAL_MST_MARK_LOOP_BIT);
        uint32_t cmd = tick < 4 ? 0x20000002ul : 0x20000000ul;
        if (!parity_odd(cmd)) cmd |= 1u;
        uint32_t g = gyro_frame(cmd);
        int16_t d[4];
        cli();
        for (uint8_t i = 0; i < 4; i++) d[i] = duty[i];
        sei();
        put1('S'); put1((uint8_t)d[0]); put1((uint8_t)((uint16_t)d[0] >> 8)); put1((uint8_t)d[1]); put1((uint8_t)((uint16_t)d[1] >> 8));
        put2('S'); put2((uint8_t)d[2]); put2((uint8_t)((uint16_t)d[2] >> 8)); put2((uint8_t)d[3]); put2((uint8_t)((uint16_t)d[3] >> 8));
        put0('T');
        put0((uint8_t)tick); put0((uint8_t)(tick >> 8));
        for (int8_t i = 3; i >= 0; i--) put0((uint8_t)(g >> (8 * i)));
        put0(parity_odd(g) && parity_odd(g >> 16));
        cli();
        int32_t c[4] = { counts[0], counts[1], counts[2], counts[3] };
        uint8_t s0 = seq[0], s1 = seq[1];
        sei();
        for (uint8_t w = 0; w < 4; w++)
            for (uint8_t i = 0; i < 4; i++) put0((uint8_t)(c[w] >> (8 * i)));
        put0(s0);
        put0(s1);
        tick++;
        PORTA &= (uint8_t)~(1u << HAL_MST_MARK_LOOP_BIT);
    }
}
