/*
 * mecanav/pid_q.h - fixed-point twin of the wheel-speed PID (mecanav/pid.h) for the ATmega32
 * slave's RPM loop: two motors must fit 2,000 cycles, and the float step costs ~3,000-4,000
 * cycles per motor in avr-libc soft float. The step has no division and no float.
 *
 * Twin contract
 *   Same law as   mecanav/pid.h: P on the error, integral in output units bounded by integral_max
 *                 with conditional integration, derivative on the measurement (none on the first
 *                 step after init/reset) with its optional low-pass, feedforward and friction
 *                 (outside the deadband), output clamp, slew limit; dt fixed at init.
 *   Differs in    formats: speeds are int16 counts of speed_lsb_radps, the output int16 counts of
 *                 output_lsb (mn_pidq_scale_t), every term an int32 in Q(shift) output LSB; the
 *                 gains rounded to 2^-shift output LSB per speed LSB (largest relative error in
 *                 gain_error_max), the low-pass factor alpha = dt / (tau + dt) to the nearest power
 *                 of two 2^-d_shift (within a factor sqrt 2);
 *                 saturation: setpoint - measurement and the measurement change at +-32767 LSB;
 *                 |out_min|, |out_max| <= 8191 LSB (init refuses more), kfriction and integral_max
 *                 cut to 8191 LSB, the slew step to 16382 LSB;
 *                 rounding: the output to the nearest LSB (ties upwards), the low-pass update
 *                 truncated towards zero (mn_fixed.h mn__shr_trunc), the deadband to the nearest
 *                 speed LSB, the limits to 2^-shift LSB.
 *   Error bound   on the same integer inputs (the float law given lsb * speed_lsb_radps), away
 *                 from the limits (no clamp, slew or integral bound acting) and with alpha a power
 *                 of two: |u - u_float / output_lsb| <= 1 + 2 gain_error_max (|P| + |I| + |D| + |FF|)
 *                 / output_lsb LSB, the terms those of the float step (last_p, integral, last_d,
 *                 last_ff): half an LSB of output rounding, the gains' relative rounding on every
 *                 term, the rest margin for the low-pass truncation and the friction's rounding.
 *   Tested by     tests/c/core/test_pid_q.c: that bound on random inputs from a seed
 *                 (tests/c/core/diff_harness.h, shared by the twins' differential tests), a closed
 *                 loop on a first-order motor against the float law, mn_pidq_q8_to_lsb over every
 *                 int16 against its bound below, init errors.
 *
 * Integers with a declared unit cross the interface, not a fixed-point format: speeds are int16
 * counts of speed_lsb_radps (e.g. encoder edges per measurement window), the output is int16
 * counts of output_lsb (e.g. one PWM compare step: output_lsb = 1/TOP in duty). Setpoints arrive
 * in rad/s and are converted once per new setpoint with mn_pidq_speed_lsb(), or from the
 * protocol's 2^-8 rad/s in integers with mn_pidq_q8_to_lsb().
 *
 * Inside, shift (<= 16) is chosen at init as large as the gains allow: every scaled gain <= 8191,
 * so a product with an int16 difference stays below 2^28 and the sum of all terms cannot overflow
 * int32 without any per-term saturation. mn_pidq_step is meant for the fast loop, the float
 * mn_pid_step for everything else (SIL, master, Python).
 */
#ifndef MECANAV_PID_Q_H
#define MECANAV_PID_Q_H

#include "mecanav/mn_types.h"
#include "mecanav/pid.h"

typedef struct mn_pidq_scale {
    mn_real_t speed_lsb_radps;  /* > 0, rad/s of one speed count */
    mn_real_t output_lsb;       /* > 0, output units of one output count */
} mn_pidq_scale_t;

typedef struct mn_pidq {
    int16_t kp_q;              /* Q(shift) output LSB per speed LSB, each gain <= 8191 */
    int16_t ki_q;              /* per speed LSB of error per step (ki dt) */
    int16_t kd_q;              /* per speed LSB of measurement change per step (kd / dt) */
    int16_t kff_q;
    int32_t kfric_q;           /* Q(shift) output LSB */
    int32_t imax_q;
    int32_t out_min_q;
    int32_t out_max_q;
    int32_t max_step_q;        /* slew per step, 0 = unlimited */
    int16_t deadband_lsb;
    uint8_t shift;
    uint8_t d_shift;           /* low-pass alpha = 2^-d_shift (0 = no filter) */
    uint8_t flags;
    bool have_prev;
    int16_t meas_prev;
    int32_t integral_q;
    int32_t d_q;
    int32_t out_q;             /* last output before rounding, Q(shift) */
    uint32_t round_bias;       /* 2^29 + half an LSB: makes the rounding shift unsigned */
    int16_t round_offset;      /* 2^29 >> shift */
    int16_t out_lsb;           /* last output */
    mn_real_t gain_error_max;  /* largest relative rounding error of a non-zero gain */
} mn_pidq_t;

/* Build the fixed-point controller from the float configuration, the integer units and the fixed
 * loop period dt_s. MN_ERR_NULL, MN_ERR_NONFINITE, MN_ERR_RANGE (bad cfg, scale or dt, output
 * limits beyond +-8191 LSB, a gain too small or too large to represent). q untouched on error. */
mn_status_t mn_pidq_init(mn_pidq_t *q, const mn_pid_config_t *cfg, const mn_pidq_scale_t *scale, mn_real_t dt_s);

/* Speed in rad/s -> nearest speed LSB count, saturated to int16. MN_ERR_NULL, MN_ERR_NONFINITE. */
mn_status_t mn_pidq_speed_lsb(const mn_pidq_scale_t *scale, mn_real_t speed_radps, int16_t *lsb);

/* Fixed-point setpoints (protocol MN_MSG_SLAVE_SETPOINT_Q, 2^-8 rad/s) -> speed LSB without float:
 *   lsb = round(w_q8radps * k_q16 / 2^16),  k_q16 = round(2^8 / speed_lsb_radps)
 * (k_q16: speed LSB per 2^-8 rad/s in Q16, fixed once per scale). Error bound: k_q16 is off the
 * exact factor by <= 1/2 (Q16; + 0.004 for the float32 quotient on the AVR), so for
 * |w_q8radps| <= 2^15 the product is off the exact w / speed_lsb by <= 2^15 * 0.504 / 2^16 < 0.26
 * LSB; after rounding the result is within 0.76 LSB of the exact value, hence within 1 LSB of
 * mn_pidq_speed_lsb() (which rounds the exact value; both saturate at +-32767).
 * MN_ERR_NULL, MN_ERR_NONFINITE, MN_ERR_RANGE if speed_lsb_radps <= 0 or the factor exceeds
 * 65534 (speed_lsb_radps below 2^8 / 65534.5 ~ 0.0039 rad/s; the product must fit int32). */
mn_status_t mn_pidq_q8_factor(const mn_pidq_scale_t *scale, uint16_t *k_q16);

/* w_q8radps (2^-8 rad/s) -> nearest speed LSB (ties upwards), saturated to +-32767, with
 * k_q16 from mn_pidq_q8_factor(). One 16 x 16 -> 32 bit multiply, no division. */
int16_t mn_pidq_q8_to_lsb(uint16_t k_q16, int16_t w_q8radps);

/* Clear integral and derivative history; the slew limit restarts from output_lsb (clamped). */
mn_status_t mn_pidq_reset(mn_pidq_t *q, int16_t output_lsb);

/* One step (q must be initialised): returns the output in output LSB. Integer inputs are always
 * valid, so there is no status. */
int16_t mn_pidq_step(mn_pidq_t *q, int16_t setpoint_lsb, int16_t measurement_lsb);

#endif /* MECANAV_PID_Q_H */
