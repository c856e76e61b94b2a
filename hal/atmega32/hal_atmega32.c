/*
 * hal/atmega32/hal_atmega32.c - the HAL of the slave board (ATmega32 @ 16 MHz).
 *
 * Timer1: fast PWM mode 14 (TOP = ICR1) on OC1A/OC1B for the two LMD18200s.
 * Timer2: CTC at 1 kHz, the RPM-loop tick (flag polled: no interrupt cost).
 * INT0/INT1: channel A of each encoder, any edge (x2 decoding, see hal/pins.h).
 * USART: the master link, interrupt-driven rings.
 */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/wdt.h>
#include <util/atomic.h>

#include "hal/hal.h"

#if F_CPU != HAL_F_CPU_HZ
#error "F_CPU must match HAL_F_CPU_HZ (hal/pins.h)"
#endif

/* ---- pins (hal/pins.h is the reference; these are the register forms of it) ---- */
#define M0_PWM_BIT HAL_SLV_M0_PWM_BIT
#define M1_PWM_BIT HAL_SLV_M1_PWM_BIT
#define MOTOR_CTRL_MASK ((1u << HAL_SLV_M0_DIR_BIT) | (1u << HAL_SLV_M0_BRAKE_BIT) | \
                         (1u << HAL_SLV_M1_DIR_BIT) | (1u << HAL_SLV_M1_BRAKE_BIT))
#define TICK_OCR 249u /* 16 MHz / 64 / 250 = 1000 Hz */

/* ---- life cycle ---- */

void hal_init(void)
{
    /* Motors braked first: BRAKE and DIR pins outputs (BRAKE = 1), PWM pins high. */
    PORTB = (uint8_t)((1u << HAL_SLV_M0_BRAKE_BIT) | (1u << HAL_SLV_M1_BRAKE_BIT));
    DDRB = MOTOR_CTRL_MASK;
    PORTD = (uint8_t)((1u << M0_PWM_BIT) | (1u << M1_PWM_BIT));
    DDRD = (uint8_t)((1u << M0_PWM_BIT) | (1u << M1_PWM_BIT)); /* encoders PD2/3/6/7 inputs */
    /* Thermal flags PA2/PA3: inputs with pull-ups. Markers/LED PC0/PC1: outputs, low. */
    PORTA = (uint8_t)((1u << HAL_SLV_M0_THERMAL_BIT) | (1u << HAL_SLV_M1_THERMAL_BIT));
    DDRA = 0;
    EEDR = 0; /* encoder x1-mode flags (encoder_isr.S) */
    PORTC = 0;
    DDRC = (uint8_t)((1u << HAL_SLV_MARK_RPM_BIT) | (1u << HAL_SLV_MARK_LINK_BIT) | (1u << HAL_SLV_LED_BIT));

    /* Timer1: mode 14 (WGM13:10 = 1110), prescaler 1, outputs disconnected until driven. */
    ICR1 = HAL_SLV_PWM_TOP;
    OCR1A = 0;
    OCR1B = 0;
    TCCR1A = (uint8_t)(1u << WGM11);
    TCCR1B = (uint8_t)((1u << WGM13) | (1u << WGM12) | (1u << CS10));

    /* Encoders: INT0 and INT1 on any logical change (ISCn1:0 = 01, x2 decoding) or on the rising
     * edge only (ISCn1:0 = 11, x1: the same handler counts A != B = B low = forward). */
#if HAL_SLV_ENC_DECODING == 2
    MCUCR = (uint8_t)((MCUCR & 0xF0u) | (1u << ISC00) | (1u << ISC10));
#else
    MCUCR = (uint8_t)((MCUCR & 0xF0u) | (1u << ISC01) | (1u << ISC00) | (1u << ISC11) | (1u << ISC10));
#endif
    GIFR = (uint8_t)((1u << INTF0) | (1u << INTF1));
}

void hal_irq_enable(void)
{
    GICR |= (uint8_t)((1u << INT0) | (1u << INT1));
    sei();
}

void hal_wdt_start(void) { wdt_enable(WDTO_60MS); }

void hal_wdt_kick(void) { wdt_reset(); }

/* ---- tick: Timer2 CTC, prescaler 64 ---- */

void hal_tick_start(void)
{
    TCNT2 = 0;
    OCR2 = TICK_OCR;
    TCCR2 = (uint8_t)((1u << WGM21) | (1u << CS22)); /* CTC, clk/64 */
    TIFR = (uint8_t)(1u << OCF2);
}

uint16_t __attribute__((noinline)) hal_tick_wait(void)
{
    uint16_t spins = 0;
    while (!(TIFR & (1u << OCF2))) {
        if (spins != UINT16_MAX) {
            spins++;
        }
    }
    TIFR = (uint8_t)(1u << OCF2);
    return spins;
}

bool hal_tick_overrun(void) { return (TIFR & (1u << OCF2)) != 0; }

uint16_t hal_tick_elapsed(void) { return TCNT2; }

uint16_t hal_tick_period(void) { return TICK_OCR + 1u; }

/* ---- markers ---- */

/* hal_mark: inline in hal/hal.h */

void hal_led(bool on)
{
    if (on) {
        PORTC |= (uint8_t)(1u << HAL_SLV_LED_BIT);
    } else {
        PORTC &= (uint8_t)~(1u << HAL_SLV_LED_BIT);
    }
}

/* ---- UART (the only USART) ---- */

#define RX_SIZE 64u /* powers of two */
#define TX_SIZE 64u
static volatile uint8_t rx_buf[RX_SIZE], tx_buf[TX_SIZE];
static volatile uint8_t rx_head, rx_tail, tx_head, tx_tail;
static volatile uint16_t rx_errors;

void hal_uart_init(uint8_t port, uint32_t baud)
{
    if (port != 0) {
        return;
    }
    uint16_t ubrr = (uint16_t)((F_CPU / 16u + baud / 2u) / baud - 1u);
    UCSRA = 0;
    UCSRC = (uint8_t)((1u << URSEL) | (1u << UCSZ1) | (1u << UCSZ0)); /* 8N1 */
    UBRRH = (uint8_t)(ubrr >> 8); /* UBRRH before UBRRL (the write of UBRRL latches the rate) */
    UBRRL = (uint8_t)ubrr;
    rx_head = rx_tail = tx_head = tx_tail = 0;
    rx_errors = 0;
    UCSRB = (uint8_t)((1u << RXCIE) | (1u << RXEN) | (1u << TXEN));
}

/* Both UART handlers re-enable interrupts as soon as their flag is cleared (reading UDR clears
 * RXC; masking UDRIE stops UDRE), so that an encoder edge waits at most ~20 cycles for them:
 * the encoder handlers' latency bounds the highest edge rate (see docs/firmware.md). */
ISR(USART_RXC_vect)
{
    uint8_t status = UCSRA;
    uint8_t byte = UDR;
    sei();
    uint8_t next = (uint8_t)((rx_head + 1u) & (RX_SIZE - 1u));
    if ((status & ((1u << FE) | (1u << DOR))) || next == rx_tail) {
        rx_errors++;
        return;
    }
    rx_buf[rx_head] = byte;
    rx_head = next;
}

ISR(USART_UDRE_vect)
{
    UCSRB &= (uint8_t)~(1u << UDRIE);
    sei();
    if (tx_tail == tx_head) {
        return;
    }
    UDR = tx_buf[tx_tail];
    tx_tail = (uint8_t)((tx_tail + 1u) & (TX_SIZE - 1u));
    cli();
    UCSRB |= (uint8_t)(1u << UDRIE);
}

bool hal_uart_write(uint8_t port, const uint8_t *data, uint8_t len)
{
    if (port != 0) {
        return false;
    }
    uint8_t used = (uint8_t)((tx_head - tx_tail) & (TX_SIZE - 1u));
    if ((uint16_t)used + len > TX_SIZE - 1u) {
        return false;
    }
    uint8_t head = tx_head;
    for (uint8_t i = 0; i < len; i++) {
        tx_buf[head] = data[i];
        head = (uint8_t)((head + 1u) & (TX_SIZE - 1u));
    }
    tx_head = head;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { UCSRB |= (uint8_t)(1u << UDRIE); }
    return true;
}

int16_t hal_uart_getc(uint8_t port)
{
    if (port != 0 || rx_tail == rx_head) {
        return -1;
    }
    uint8_t byte = rx_buf[rx_tail];
    rx_tail = (uint8_t)((rx_tail + 1u) & (RX_SIZE - 1u));
    return byte;
}

uint16_t hal_uart_rx_errors(uint8_t port)
{
    uint16_t n = 0;
    if (port == 0) {
        ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { n = rx_errors; }
    }
    return n;
}

/* ---- motors ---- */

void hal_motor_set(uint8_t motor, int16_t duty)
{
    bool reverse = duty < 0;
    uint16_t mag = (uint16_t)(reverse ? -(int32_t)duty : duty);
    if (mag > HAL_MOTOR_DUTY_MAX) {
        mag = HAL_MOTOR_DUTY_MAX;
    }
    uint8_t dir_bit = motor ? HAL_SLV_M1_DIR_BIT : HAL_SLV_M0_DIR_BIT;
    uint8_t brake_bit = motor ? HAL_SLV_M1_BRAKE_BIT : HAL_SLV_M0_BRAKE_BIT;
    uint8_t pwm_bit = motor ? M1_PWM_BIT : M0_PWM_BIT;
    uint8_t com_bit = motor ? COM1B1 : COM1A1;
    uint8_t portb = PORTB;
    portb = reverse ? (uint8_t)(portb & ~(1u << dir_bit)) : (uint8_t)(portb | (1u << dir_bit));
    portb = (uint8_t)(portb & ~(1u << brake_bit));
    if (mag == 0) {
        TCCR1A &= (uint8_t)~(1u << com_bit); /* true 0 %: pin low, not a one-count spike */
        PORTD &= (uint8_t)~(1u << pwm_bit);
    } else {
        if (motor) {
            OCR1B = mag - 1u;
        } else {
            OCR1A = mag - 1u;
        }
        TCCR1A |= (uint8_t)(1u << com_bit);
    }
    PORTB = portb;
}

void hal_motor_brake(uint8_t motor)
{
    uint8_t brake_bit = motor ? HAL_SLV_M1_BRAKE_BIT : HAL_SLV_M0_BRAKE_BIT;
    uint8_t pwm_bit = motor ? M1_PWM_BIT : M0_PWM_BIT;
    uint8_t com_bit = motor ? COM1B1 : COM1A1;
    TCCR1A &= (uint8_t)~(1u << com_bit);
    PORTD |= (uint8_t)(1u << pwm_bit);
    if (motor) {
        OCR1B = HAL_SLV_PWM_TOP;
    } else {
        OCR1A = HAL_SLV_PWM_TOP;
    }
    PORTB |= (uint8_t)(1u << brake_bit);
}

uint8_t hal_motor_faults(void)
{
    uint8_t pins = (uint8_t)~PINA;
    return (uint8_t)(((pins >> HAL_SLV_M0_THERMAL_BIT) & 1u) | (((pins >> HAL_SLV_M1_THERMAL_BIT) & 1u) << 1));
}

/* ---- encoders: x2 on channel A's edges, B read in the handler (encoder_isr.S) ---- */

#if (HAL_SLV_ENC0_A_BIT != 2) || (HAL_SLV_ENC0_B_BIT != 6) || (HAL_SLV_ENC1_A_BIT != 3) || (HAL_SLV_ENC1_B_BIT != 7)
#error "encoder_isr.S is written for A0=PD2, B0=PD6, A1=PD3, B1=PD7"
#endif

extern volatile int16_t hal_enc_count[HAL_MOTOR_COUNT]; /* written by the handlers */

/* Adaptive decoding (x2 units throughout): rising-edge-only interrupts above X1_ON counts per ms,
 * back to every edge below X1_OFF. At speed the direction cannot dither, so x1 loses nothing;
 * at low speed x2 keeps counting right when the shaft oscillates about an edge. */
#define X1_ON_CPMS 24  /* ~9.8 rad/s of the wheel, 24 000 edges/s */
#define X1_OFF_CPMS 16

void hal_encoder_speed_hint(uint8_t motor, int16_t counts_per_ms)
{
#if HAL_SLV_ENC_DECODING == 2
    static int8_t last_dir[HAL_MOTOR_COUNT] = {1, 1};
    if (motor >= HAL_MOTOR_COUNT) {
        return;
    }
    uint8_t mode = (uint8_t)(1u << motor), req = (uint8_t)(1u << (motor + 2));
    int16_t a = counts_per_ms < 0 ? (int16_t)-counts_per_ms : counts_per_ms;
    if (counts_per_ms != 0) {
        last_dir[motor] = counts_per_ms > 0 ? 1 : -1;
    }
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
    {
        uint8_t e = EEDR;
        bool x1 = (e & mode) != 0;
        bool want = x1 ? (a >= X1_OFF_CPMS) : (a > X1_ON_CPMS);
        if (x1 && a == 0) {
            /* Stopped while still x1 (a stop too quick for a rising edge to carry the request):
             * switch here. With A low the x1 count lags x2 by the last falling edge. */
            uint8_t a_mask = (uint8_t)(1u << (motor ? HAL_SLV_ENC1_A_BIT : HAL_SLV_ENC0_A_BIT));
            if (!(PIND & a_mask)) {
                hal_enc_count[motor] = (int16_t)(hal_enc_count[motor] + last_dir[motor]);
            }
            MCUCR &= (uint8_t)~(1u << (motor ? ISC11 : ISC01));
            GIFR = (uint8_t)(1u << (motor ? INTF1 : INTF0));
            EEDR = (uint8_t)(e & ~(mode | req));
        } else {
            /* the handler applies the request (encoder_isr.S); withdraw it if no longer wanted */
            EEDR = want != x1 ? (uint8_t)(e | req) : (uint8_t)(e & ~req);
        }
    }
#else
    (void)motor;
    (void)counts_per_ms;
#endif
}

void hal_encoder_read(int16_t counts[HAL_MOTOR_COUNT])
{
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
    {
        counts[0] = hal_enc_count[0];
        counts[1] = hal_enc_count[1];
    }
}
