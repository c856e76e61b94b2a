/*
 * hal/atmega32/encoder_isr.S - x2 quadrature decoding of the two encoders (hand-written: the
 * compiler's version of the same handler took 53 cycles, this one 44 (x2) / 46 (x1) incl. the 4-cycle response
 * and the vector jump; at 2 m/s the two handlers run ~128 000 times a second).
 *
 * INT0 fires on every edge of encoder 0's channel A (PD2), INT1 on every edge of encoder 1's
 * channel A (PD3). PIND is read once; channel B is PD6 / PD7, i.e. A's bit + 4, so after
 * `swap` (nibble exchange) A sits on B's bit and one `eor` gives A xor B there:
 *   A != B -> +1 (A leads B: forward),  A == B -> -1.
 * The counters are 16 bit and wrap (hal_encoder_read() takes int16 differences: a reader that
 * is late by a few ticks loses nothing). Registers: r24/r25 and SREG (T flag used) are saved.
 *
 * Adaptive x1: EEDR (the EEPROM data register, unused otherwise, and bit-testable with sbic) holds
 * bit idx = encoder idx counts x1 (rising edges only, 2 per edge: the counter keeps x2 units
 * while the interrupt rate halves) and bit idx+2 = a change of that mode is requested (set by
 * hal_encoder_speed_hint() from the speed). The handler applies a request itself, right after a
 * rising edge, where the two modes' counts agree: no count is lost or corrected.
 */
#include <avr/io.h>

    .section .bss.hal_enc_count, "aw", @nobits
    .global hal_enc_count
hal_enc_count:
    .skip 4                     ; int16 [0] encoder 0, [1] encoder 1 (little endian)

    .text

/* vec, counter index, B bit (= A bit + 4), A bit, ISCn1 bit, INTFn bit */
.macro ENC_HANDLER vec, idx, bbit, abit, iscbit, intfbit
    .global \vec
\vec:
    push r24
    in   r24, _SFR_IO_ADDR(SREG)
    push r24
    push r25
    in   r24, _SFR_IO_ADDR(PIND)
    mov  r25, r24
    swap r25                    ; A (bit bbit-4) now on bit bbit
    eor  r25, r24               ; bit bbit = A xor B
    bst  r25, \bbit             ; T = A xor B
    lds  r24, hal_enc_count + 2 * \idx
    lds  r25, hal_enc_count + 2 * \idx + 1
    brts 1f
    sbiw r24, 1                 ; A == B: -1
    sbic _SFR_IO_ADDR(EEDR), \idx
    sbiw r24, 1                 ; x1 mode: -2
    rjmp 2f
1:  adiw r24, 1                 ; A != B: +1 (A leads B: forward)
    sbic _SFR_IO_ADDR(EEDR), \idx
    adiw r24, 1                 ; x1 mode: +2
2:  sts  hal_enc_count + 2 * \idx + 1, r25
    sts  hal_enc_count + 2 * \idx, r24
    sbic _SFR_IO_ADDR(EEDR), \idx + 2
    rjmp 5f                     ; a mode change is requested
4:  pop  r25
    pop  r24
    out  _SFR_IO_ADDR(SREG), r24
    pop  r24
    reti
    /* Mode change, applied only with A high (just after a rising edge): there x1 and x2 counts
     * agree, and A's next edge is half a period away. This edge was counted in the old mode. */
5:  sbis _SFR_IO_ADDR(PIND), \abit
    rjmp 4b
    in   r24, _SFR_IO_ADDR(EEDR)
    ldi  r25, (1 << \idx) | (1 << (\idx + 2))
    eor  r24, r25               ; toggle the mode bit, clear the request
    out  _SFR_IO_ADDR(EEDR), r24
    in   r24, _SFR_IO_ADDR(MCUCR)
    ldi  r25, (1 << \iscbit)
    eor  r24, r25               ; ISCn1: 0 = every edge (x2), 1 = rising edge (x1)
    out  _SFR_IO_ADDR(MCUCR), r24
    ldi  r24, (1 << \intfbit)
    out  _SFR_IO_ADDR(GIFR), r24 ; a flag raised by the ISC change itself is not an edge
    rjmp 4b
.endm

    ENC_HANDLER INT0_vect, 0, 6, 2, ISC01, INTF0
    ENC_HANDLER INT1_vect, 1, 7, 3, ISC11, INTF1
