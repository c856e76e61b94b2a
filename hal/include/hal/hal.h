/*
 * hal/hal.h - the whole port contract between the mecanav firmware and a chip.
 *
 * The firmware (firmware/master, firmware/slave) talks to hardware only through these functions;
 * the portable core (core/) never does. One implementation per chip: hal/atmega32/ (slave board)
 * and hal/atmega2560/ (master board). Pins and rates: hal/pins.h (table: firmware/pins.md).
 * A function marked [slave] or [master] exists only on that board's chip.
 *
 * Concurrency: functions are called from the main loop only, unless marked "ISR-safe". The
 * HAL's own interrupt handlers (UART, encoders, SPI) share state with it through short
 * interrupt-locked sections; none of them calls back into the firmware.
 */
#ifndef HAL_HAL_H
#define HAL_HAL_H

#include <stdbool.h>
#include <stdint.h>

#include "hal/pins.h"

/* --- life cycle ------------------------------------------------------------------------------ */

/* Put every pin in its safe state (motors braked, CS high, markers low), configure clocks and
 * peripherals, start nothing that interrupts. Call once, first, with interrupts disabled. */
void hal_init(void);

/* Enable interrupts globally (after the firmware has initialised its own state). */
void hal_irq_enable(void);

/* Start the hardware watchdog (chip reset after ~60 ms without hal_wdt_kick()). A reset puts
 * the pins in their reset state; the boards' pull-ups then brake the motors. */
void hal_wdt_start(void);

/* Restart the watchdog period. Call once per tick. */
void hal_wdt_kick(void);

/* --- periodic tick --------------------------------------------------------------------------- */

/* Start the periodic tick: HAL_SLV_TICK_HZ on the slave, HAL_MST_TICK_HZ on the master. */
void hal_tick_start(void);

/* Busy-wait until the next tick, then consume it; returns the number of spins of the wait loop
 * (saturated at 65535). Nothing else runs in here except interrupt handlers: the simulation
 * harness counts the cycles spent inside this function as idle time (CPU load = 1 - idle), and
 * the firmware compares the spins with those of a whole idle tick measured at boot for its own
 * load figure (interrupt handlers during the wait stretch it without adding spins). */
uint16_t hal_tick_wait(void);

/* True when the next tick has already come while the current one's work is still running:
 * a loop overrun. Does not consume the tick. */
bool hal_tick_overrun(void);

/* Timer counts since the current tick began, and counts per tick period (for the loop-time
 * figures the firmware reports: elapsed / period = fraction of the period used). */
uint16_t hal_tick_elapsed(void);
uint16_t hal_tick_period(void);

/* --- markers (measurement) ------------------------------------------------------------------- */

/* Drive marker pin `marker` (hal/pins.h: slave 0 = PC0 around the RPM loop, 1 = PC6 around the
 * link service; master 0 = PA0
 * around the position loop, 1 = PA1 around the odometry update, 2 = PA2 around the position
 * controller). The simavr harness times the code from these edges. Unknown markers: no-op. */
#if defined(__AVR_ATmega2560__) || defined(__AVR_ATmega32__)
/* Inline on the boards: the markers sit on the measured paths, and a constant marker and state
 * make this one SBI/CBI (2 cycles) where a call costs ~20. */
#include <avr/io.h>
static inline void hal_mark(uint8_t marker, bool on)
{
#if defined(__AVR_ATmega2560__)
    if (marker > 2) {
        return;
    }
    const uint8_t bit = (uint8_t)(1u << (HAL_MST_MARK_LOOP_BIT + marker));
    if (on) {
        PORTA |= bit;
    } else {
        PORTA &= (uint8_t)~bit;
    }
#else
    if (marker > 1) {
        return;
    }
    const uint8_t bit = (uint8_t)(1u << (marker == 0 ? HAL_SLV_MARK_RPM_BIT : HAL_SLV_MARK_LINK_BIT));
    if (on) {
        PORTC |= bit;
    } else {
        PORTC &= (uint8_t)~bit;
    }
#endif
}
#else
void hal_mark(uint8_t marker, bool on);
#endif

/* Status LED on or off. */
void hal_led(bool on);

/* --- UART ------------------------------------------------------------------------------------ */

/* Open USART port (slave: 0; master: 0 host, 1 slave 0, 2 slave 1) at baud, 8N1, with an
 * interrupt-driven receive ring and transmit ring. */
void hal_uart_init(uint8_t port, uint32_t baud);

/* Queue len bytes for transmission. All or nothing: returns false (and queues nothing) when the
 * transmit ring has no room for all of them. */
bool hal_uart_write(uint8_t port, const uint8_t *data, uint8_t len);

/* Zero-copy transmit [master]: a pointer to len contiguous free bytes of the port's transmit ring,
 * or NULL when the ring has no such run (then write a copy with hal_uart_write). Write the bytes
 * there, then hal_uart_tx_finish: nothing is sent before. A ring found empty restarts at its first
 * byte, so a port drained since the last frame always has the room. One claim at a time per port,
 * and no hal_uart_write on that port between claim and finish. */
uint8_t *hal_uart_tx_claim(uint8_t port, uint8_t len);

/* Queue the first n bytes written at the pointer of the last claim (n is capped to the claimed
 * length). */
void hal_uart_tx_finish(uint8_t port, uint8_t n);

/* Next received byte 0..255, or -1 when the receive ring is empty. */
int16_t hal_uart_getc(uint8_t port);

/* Bytes lost since init: receive ring full or hardware overrun/frame error. */
uint16_t hal_uart_rx_errors(uint8_t port);

/* --- motors and encoders [slave] -------------------------------------------------------------- */

/* Full-scale duty: hal_motor_set(m, HAL_MOTOR_DUTY_MAX) is 100 % forward. */
enum { HAL_MOTOR_DUTY_MAX = HAL_SLV_PWM_TOP + 1, HAL_MOTOR_COUNT = 2 };

/* Drive motor 0/1 with a signed duty in -HAL_MOTOR_DUTY_MAX..+HAL_MOTOR_DUTY_MAX (clamped):
 * sign -> DIR pin, magnitude -> PWM, BRAKE released. */
void hal_motor_set(uint8_t motor, int16_t duty);

/* Dynamic brake of motor 0/1: BRAKE = 1 with the PWM pin held high (LMD18200 truth table). */
void hal_motor_brake(uint8_t motor);

/* Bit m set: motor m's driver reports thermal warning (LMD18200 flag pin low). */
uint8_t hal_motor_faults(void);

/* Snapshot of both encoders' counters, taken atomically: 16-bit, wrapping, x2 decoding
 * (HAL_SLV_ENC_COUNTS_PER_REV per motor turn). The caller extends them to 32 bits by taking
 * int16 differences at least once per 32767 counts (every tick is plenty). */
void hal_encoder_read(int16_t counts[HAL_MOTOR_COUNT]);

/* Tell the decoder how fast encoder `motor` turns (signed counts per ms, e.g. from the speed
 * window). At x2 the HAL switches that encoder to rising-edge interrupts (counting 2 per edge,
 * same units) above ~24 counts/ms and back below ~16, halving the interrupt load at speed while
 * keeping x2's immunity to dither at low speed. The interrupt handler makes the switch right
 * after a rising edge, where both modes' counts agree. No-op when built for x1. */
void hal_encoder_speed_hint(uint8_t motor, int16_t counts_per_ms);

/* --- gyro SPI [master] ----------------------------------------------------------------------- */

/* Start one 32-bit SPI transfer to the ADXRS450 (CS low, 4 bytes MSB first, CS high),
 * interrupt-driven; returns false if the previous transfer is still running. */
bool hal_spi_start32(uint32_t tx);

/* True once the transfer started by hal_spi_start32() has finished; *rx is the word received.
 * Returns false while running or when no transfer was started since the last completed poll. */
bool hal_spi_poll32(uint32_t *rx);

#endif /* HAL_HAL_H */
