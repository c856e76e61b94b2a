/*
 * hal/pins.h - pin map of the two mecanav boards (ATmega2560 master, ATmega32 slave).
 *
 * This header is the single source of the wiring. It includes nothing and defines only integer
 * and character constants, so host programs (the simavr harnesses, the PIL co-simulation) can
 * include it too: a port is named by its letter ('A'..'L', as simavr's AVR_IOCTL_IOPORT_GETIRQ
 * expects) and a pin by its bit number 0..7. Human-readable table and electrical notes:
 * firmware/pins.md. Stable: changing a value here is an interface change for pil/.
 */
#ifndef HAL_PINS_H
#define HAL_PINS_H

#define HAL_F_CPU_HZ 16000000UL /* both boards: 16 MHz crystal */

/* ------------------------------------------------------------------------------------------ */
/* ATmega32 slave (one firmware image for both slaves; two motors, index 0 and 1)              */
/* ------------------------------------------------------------------------------------------ */
/* Motor PWM to LMD18200 PWM input: Timer1 fast PWM mode 14 (TOP = ICR1), prescaler 1,
 * non-inverting. ICR1 = HAL_SLV_PWM_TOP -> 16 MHz / 800 = 20 kHz. Duty = (OCR1x + 1) / (TOP + 1)
 * while COM1x1 is set; with COM1x cleared the pin is a plain output (low = 0 %, high = 100 %). */
#define HAL_SLV_PWM_TOP 799
#define HAL_SLV_M0_PWM_PORT 'D' /* OC1A */
#define HAL_SLV_M0_PWM_BIT 5
#define HAL_SLV_M1_PWM_PORT 'D' /* OC1B */
#define HAL_SLV_M1_PWM_BIT 4
/* LMD18200 DIRECTION: 1 = positive duty = wheel rolls forward (robot +x for that wheel's drive
 * direction) and the encoder counts up. Right-side motors are mirrored by wiring, not firmware. */
#define HAL_SLV_M0_DIR_PORT 'B'
#define HAL_SLV_M0_DIR_BIT 0
#define HAL_SLV_M1_DIR_PORT 'B'
#define HAL_SLV_M1_DIR_BIT 3
/* LMD18200 BRAKE: 1 = brake. The firmware brakes with BRAKE = 1 AND PWM pin = 1 (LMD18200 truth
 * table: BRAKE=1, PWM=1 shorts the motor through the high-side switches; BRAKE=1, PWM=0 is all
 * switches off = coast). Boards: pull-ups on BRAKE and PWM, so a slave in reset brakes. */
#define HAL_SLV_M0_BRAKE_PORT 'B'
#define HAL_SLV_M0_BRAKE_BIT 1
#define HAL_SLV_M1_BRAKE_PORT 'B'
#define HAL_SLV_M1_BRAKE_BIT 4
/* Quadrature encoders (512 lines per channel, on the motor shaft). Channel A on INT0/INT1, any
 * logical change (ISCn = 01): x2 decoding, 1024 counts per motor turn. Channel B a plain input on
 * the same port, read in the ISR: count += (A xor B) ? +1 : -1, so A leading B = forward = +.
 * At speed the HAL counts rising edges only, 2 each (same units; hal.h hal_encoder_speed_hint). */
#ifndef HAL_SLV_ENC_DECODING
#define HAL_SLV_ENC_DECODING 2 /* 2: x2 (default, both edges of A); 1: x1 (rising edges of A) */
#endif
#define HAL_SLV_ENC_LINES 512
#define HAL_SLV_ENC_COUNTS_PER_REV (HAL_SLV_ENC_LINES * HAL_SLV_ENC_DECODING) /* 1024 at x2 */
#define HAL_SLV_ENC0_A_PORT 'D' /* INT0 */
#define HAL_SLV_ENC0_A_BIT 2
#define HAL_SLV_ENC0_B_PORT 'D'
#define HAL_SLV_ENC0_B_BIT 6
#define HAL_SLV_ENC1_A_PORT 'D' /* INT1 */
#define HAL_SLV_ENC1_A_BIT 3
#define HAL_SLV_ENC1_B_PORT 'D'
#define HAL_SLV_ENC1_B_BIT 7
/* LMD18200 current sense (377 uA/A into a resistor) on ADC0/ADC1; thermal flag (open drain,
 * active low) on PA2/PA3 with pull-ups. Read as status; not needed by the simulation. */
#define HAL_SLV_M0_ISENSE_ADC 0
#define HAL_SLV_M1_ISENSE_ADC 1
#define HAL_SLV_M0_THERMAL_PORT 'A'
#define HAL_SLV_M0_THERMAL_BIT 2
#define HAL_SLV_M1_THERMAL_PORT 'A'
#define HAL_SLV_M1_THERMAL_BIT 3
/* Link to the master: the chip's only USART (PD0 RXD, PD1 TXD), 8N1. */
#define HAL_SLV_UART 0
#define HAL_SLV_UART_BAUD 250000UL /* UBRR = 3, U2X = 0: 0.0 % error at 16 MHz */
/* Markers for measurement in simavr (also handy on a scope): PC0 high while the RPM loop runs.
 * PC1 = fault LED (on while braked by the link watchdog). */
#define HAL_SLV_MARK_PORT 'C'
#define HAL_SLV_MARK_RPM_BIT 0
#define HAL_SLV_MARK_LINK_BIT 6 /* PC6: marker 1, high while the link is serviced (PC2..5 = JTAG) */
#define HAL_SLV_LED_PORT 'C'
#define HAL_SLV_LED_BIT 1
/* RPM-loop tick: Timer2 CTC, prescaler 64, OCR2 = 249 -> 1000 Hz (flag polled, no ISR). */
#define HAL_SLV_TICK_HZ 1000

/* ------------------------------------------------------------------------------------------ */
/* ATmega2560 master                                                                          */
/* ------------------------------------------------------------------------------------------ */
/* USART0 (PE0 RXD0, PE1 TXD0): host PC (the USB bridge of an Arduino-Mega-style board). */
#define HAL_MST_HOST_UART 0
#define HAL_MST_HOST_BAUD 115200UL /* U2X = 1, UBRR = 16: +2.1 % */
/* USART1 (PD2 RXD1, PD3 TXD1): slave 0 = wheels FL (motor 0) and FR (motor 1).
 * USART2 (PH0 RXD2, PH1 TXD2): slave 1 = wheels RL (motor 0) and RR (motor 1). */
#define HAL_MST_SLAVE0_UART 1
#define HAL_MST_SLAVE1_UART 2
#define HAL_MST_SLAVE_BAUD 250000UL
/* ADXRS450 gyro on SPI: mode 0, MSB first, SCK = F_CPU/16 = 1 MHz, one 32-bit frame (4 bytes,
 * CS held low across them) per position-loop tick. SS/PB0 is the gyro's CS (active low). */
#define HAL_MST_SPI_SCK_PORT 'B'
#define HAL_MST_SPI_SCK_BIT 1
#define HAL_MST_SPI_MOSI_PORT 'B'
#define HAL_MST_SPI_MOSI_BIT 2
#define HAL_MST_SPI_MISO_PORT 'B'
#define HAL_MST_SPI_MISO_BIT 3
#define HAL_MST_GYRO_CS_PORT 'B'
#define HAL_MST_GYRO_CS_BIT 0
/* Optional ADXL355 accelerometer on the same SPI bus (mode 0, MSB first): CS on PB4 (Arduino 10). */
#define HAL_MST_ACCEL_CS_PORT 'B'
#define HAL_MST_ACCEL_CS_BIT 4
/* Markers: PA0 high while the position-loop iteration runs, PA1 during the odometry update,
 * PA2 during the position-controller step; LED on PB7 (Arduino pin 13). */
#define HAL_MST_MARK_PORT 'A'
#define HAL_MST_MARK_LOOP_BIT 0
#define HAL_MST_MARK_ODOM_BIT 1
#define HAL_MST_MARK_POSCTL_BIT 2
#define HAL_MST_LED_PORT 'B'
#define HAL_MST_LED_BIT 7
/* Position-loop tick: Timer1 CTC (mode 4), prescaler 64, OCR1A = 2499 -> 100 Hz (flag polled). */
#define HAL_MST_TICK_HZ 100

#endif /* HAL_PINS_H */
