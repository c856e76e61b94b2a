/*
 * hal/atmega32/encoder_isr.S - x2 quadrature decoding of the two encoders (hand-written: the
 * compiler's version of the same handler took 53 cycles, this one 42 incl. the 4-cycle response
 * and the vector jump; at 2 m/s the two handlers run ~128 000 times a second).
 *
 * INT0 fires on every edge of encoder 0's channel A (PD2), INT1 on every edge of encoder 1's
 * channel A (PD3). PIND is read once; channel B is PD6 / PD7, i.e. A's bit + 4, so after
 * `swap` (nibble exchange) A sits on B's bit and one `eor` gives A xor B there:
 *   A != B -> +1 (A leads B: forward),  A == B -> -1.
 * The counters are 16 bit and wrap (hal_encoder_read() takes int16 differences: a reader that
 * is late by a few ticks loses nothing). Registers: r24/r25 and SREG (T flag used) are saved.
 */
#include <avr/io.h>

    .section .bss.hal_enc_count, "aw", @nobits
    .global hal_enc_count
hal_enc_count:
    .skip 4                     ; int16 [0] encoder 0, [1] encoder 1 (little endian)

    .text

.macro ENC_HANDLER vec, idx, bbit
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
    rjmp 2f
1:  adiw r24, 1                 ; A != B: +1 (A leads B: forward)
2:  sts  hal_enc_count + 2 * \idx + 1, r25
    sts  hal_enc_count + 2 * \idx, r24
    pop  r25
    pop  r24
    out  _SFR_IO_ADDR(SREG), r24
    pop  r24
    reti
.endm

    ENC_HANDLER INT0_vect, 0, 6
    ENC_HANDLER INT1_vect, 1, 7
