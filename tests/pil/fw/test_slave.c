/*
 * test_slave.c - ATmega32 test firmware for the PIL harness's own tests (not the product
 * firmware): exercises the slave wiring of hal/pins.h with the simplest code that can be checked.
 *
 * - Timer1 fast PWM mode 14, ICR1 = 799, OC1A/OC1B non-inverting; DIR / BRAKE on PB0/PB1, PB3/PB4.
 * - Encoders: x2 decoding as the product firmware does (INT0/INT1 any edge on A, B read in the ISR).
 * - USART 250000 8N1. Command frame from the master: 'S', duty0 (int16 LE), duty1 (int16 LE):
 *   signed counts of TOP+1 = 800, sign = direction. Reply: 'C', count0 (int32 LE), count1,
 *   sequence (uint8).
 * - Watchdog: no valid command for 30 ms -> BRAKE = 1 with the PWM pin high on both motors.
 * - 1 kHz tick (Timer2 CTC) with the PC0 marker high during the tick's work.
 */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <stdint.h>

#include "hal/pins.h"

static volatile int32_t count[2];

ISR(INT0_vect)
{
    uint8_t p = PIND;
    uint8_t a = (p >> HAL_SLV_ENC0_A_BIT) & 1u, b = (p >> HAL_SLV_ENC0_B_BIT) & 1u;
    count[0] += (a != b) ? 1 : -1;
}

ISR(INT1_vect)
{
    uint8_t p = PIND;
    uint8_t a = (p >> HAL_SLV_ENC1_A_BIT) & 1u, b = (p >> HAL_SLV_ENC1_B_BIT) & 1u;
    count[1] += (a != b) ? 1 : -1;
}

static void uart_put(uint8_t c)
{
    while (!(UCSRA & (1 << UDRE))) {
    }
    UDR = c;
}

static void set_motor(uint8_t m, int16_t duty, uint8_t brake)
{
    uint8_t dir_bit = m == 0 ? HAL_SLV_M0_DIR_BIT : HAL_SLV_M1_DIR_BIT;
    uint8_t brk_bit = m == 0 ? HAL_SLV_M0_BRAKE_BIT : HAL_SLV_M1_BRAKE_BIT;
    uint8_t com = m == 0 ? (1 << COM1A1) : (1 << COM1B1);
    uint8_t pwm_bit = m == 0 ? HAL_SLV_M0_PWM_BIT : HAL_SLV_M1_PWM_BIT;
    if (brake) {
        TCCR1A &= (uint8_t)~com;
        PORTD |= (uint8_t)(1u << pwm_bit);
        PORTB |= (uint8_t)(1u << brk_bit);
        return;
    }
    PORTB &= (uint8_t)~(1u << brk_bit);
    if (duty < 0) {
        PORTB &= (uint8_t)~(1u << dir_bit);
        duty = (int16_t)-duty;
    } else {
        PORTB |= (uint8_t)(1u << dir_bit);
    }
    if (duty == 0) {
        TCCR1A &= (uint8_t)~com;
        PORTD &= (uint8_t)~(1u << pwm_bit);
        return;
    }
    if (duty > HAL_SLV_PWM_TOP + 1) duty = HAL_SLV_PWM_TOP + 1;
    if (m == 0) OCR1A = (uint16_t)(duty - 1);
    else OCR1B = (uint16_t)(duty - 1);
    TCCR1A |= com;
}

int main(void)
{
    DDRB = (1 << HAL_SLV_M0_DIR_BIT) | (1 << HAL_SLV_M0_BRAKE_BIT) | (1 << HAL_SLV_M1_DIR_BIT) | (1 << HAL_SLV_M1_BRAKE_BIT);
    DDRD = (1 << HAL_SLV_M0_PWM_BIT) | (1 << HAL_SLV_M1_PWM_BIT) | (1 << PD1);
    DDRC = (1 << HAL_SLV_MARK_RPM_BIT) | (1 << HAL_SLV_LED_BIT);
    /* Timer1 fast PWM, mode 14 (WGM13:10 = 1110), TOP = ICR1, prescaler 1 */
    ICR1 = HAL_SLV_PWM_TOP;
    TCCR1A = (1 << WGM11);
    TCCR1B = (1 << WGM13) | (1 << WGM12) | (1 << CS10);
    /* Timer2 CTC 1 kHz: prescaler 64, OCR2 = 249 */
    OCR2 = 249;
    TCCR2 = (1 << WGM21) | (1 << CS22);
    /* encoders: any logical change on INT0 / INT1 */
    MCUCR = (1 << ISC00) | (1 << ISC10);
    GICR = (1 << INT0) | (1 << INT1);
    /* USART 250000 8N1: UBRRH = 0 before UBRRL (docs/toolchain.md) */
    UBRRH = 0;
    UBRRL = 3;
    UCSRB = (1 << RXEN) | (1 << TXEN);
    UCSRC = (1 << URSEL) | (1 << UCSZ1) | (1 << UCSZ0);
    set_motor(0, 0, 1);
    set_motor(1, 0, 1);
    sei();

    uint8_t buf[5], n = 0, seq = 0;
    uint16_t silent_ms = 1000;
    for (;;) {
        if (UCSRA & (1 << RXC)) {
            uint8_t c = UDR;
            if (n == 0 && c != 'S') continue;
            buf[n++] = c;
            if (n == 5) {
                n = 0;
                int16_t d0 = (int16_t)(buf[1] | (uint16_t)buf[2] << 8);
                int16_t d1 = (int16_t)(buf[3] | (uint16_t)buf[4] << 8);
                silent_ms = 0;
                PORTC &= (uint8_t)~(1u << HAL_SLV_LED_BIT);
                set_motor(0, d0, 0);
                set_motor(1, d1, 0);
                cli();
                int32_t c0 = count[0], c1 = count[1];
                sei();
                uart_put('C');
                for (uint8_t i = 0; i < 4; i++) uart_put((uint8_t)(c0 >> (8 * i)));
                for (uint8_t i = 0; i < 4; i++) uart_put((uint8_t)(c1 >> (8 * i)));
                uart_put(seq++);
            }
        }
        if (TIFR & (1 << OCF2)) {
            TIFR = (1 << OCF2);
            PORTC |= (1u << HAL_SLV_MARK_RPM_BIT);
            if (silent_ms < 1000) silent_ms++;
            if (silent_ms == 30) {
                set_motor(0, 0, 1);
                set_motor(1, 0, 1);
                PORTC |= (1u << HAL_SLV_LED_BIT);
            }
            PORTC &= (uint8_t)~(1u << HAL_SLV_MARK_RPM_BIT);
        }
    }
}
