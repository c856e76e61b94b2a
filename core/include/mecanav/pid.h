/*
 * mecanav/pid.h - wheel-speed PID controller (the slave's fast RPM loop, also used by SIL).
 *
 * Units: setpoint and measurement in rad/s of the wheel; the output is in "output units", which
 * are whatever the limits out_min/out_max are expressed in: PWM duty in -1..1 on the firmware
 * (the default use), or volts at the motor terminals. Every gain converts rad/s (or rad/s * s,
 * rad/s / s) into those output units.
 *
 * Control law for one step of length dt (e = setpoint - measurement):
 *
 *   P  = kp * e
 *   I += ki * e * dt                       integral stored in output units, |I| <= integral_max
 *   D  = -kd * (meas - meas_prev) / dt     derivative on measurement: a setpoint step adds no kick,
 *                                          and the first step after init/reset adds no D at all
 *   Df += alpha * (D - Df)                 optional first-order low-pass, alpha = dt / (tau + dt)
 *   FF = kff * setpoint + kfriction * sign(setpoint)    (friction term only if |sp| > deadband)
 *   u  = clamp(P + I + Df + FF, out_min, out_max)
 *   u  = u_prev + clamp(u - u_prev, -slew * dt, +slew * dt)        (slew limit, "no sudden changes")
 *
 * Anti-windup: when the output is limited (clamp or slew) and this step's integral increment
 * pushes further into the limit, the increment is discarded (conditional integration).
 *
 * Cost (AVR soft float): the step has no division. The products ki*dt, kd/dt, alpha and
 * slew*dt are precomputed whenever dt differs from the previous call's dt (one-off divisions),
 * and terms whose gain is zero are skipped by flags computed at configuration time.
 *
 * Robots shouldn't quit: a bad configuration is rejected with an error and the previous one is
 * kept; non-finite inputs or dt <= 0 return an error with the state unchanged.
 */
#ifndef MECANAV_PID_H
#define MECANAV_PID_H

#include "mecanav/mn_types.h"

/* Gains and limits. All values finite. */
typedef struct mn_pid_config {
    mn_real_t kp;                      /* >= 0, output units per rad/s of error */
    mn_real_t ki;                      /* >= 0, output units per (rad/s * s) of error */
    mn_real_t kd;                      /* >= 0, output units per (rad/s per s) of measurement change */
    mn_real_t kff;                     /* >= 0, output units per rad/s of setpoint (feedforward) */
    mn_real_t kfriction;               /* >= 0, output units added with the sign of the setpoint */
    mn_real_t friction_deadband_radps; /* >= 0, no friction term while |setpoint| <= this */
    mn_real_t d_filter_tau_s;          /* >= 0, derivative low-pass time constant, 0 = no filter */
    mn_real_t integral_max;            /* >= 0, |integral| bound in output units */
    mn_real_t out_min;                 /* output clamp, out_min < out_max */
    mn_real_t out_max;
    mn_real_t slew_per_s;              /* >= 0, max |output change| per second, 0 = unlimited */
} mn_pid_config_t;

/* Controller state. Read-only for callers; change it only through the functions below. */
typedef struct mn_pid {
    mn_pid_config_t cfg;
    /* coefficients valid for dt_cached_s (0 = none yet) */
    mn_real_t dt_cached_s;
    mn_real_t ki_dt;       /* ki * dt */
    mn_real_t kd_inv_dt;   /* kd / dt */
    mn_real_t alpha;       /* dt / (tau + dt) */
    mn_real_t max_step;    /* slew_per_s * dt */
    uint8_t flags;         /* which terms are active, from cfg */
    /* dynamic state */
    bool have_prev;        /* meas_prev valid (false after init/reset: no D on the first step) */
    mn_real_t meas_prev_radps;
    mn_real_t integral;    /* output units */
    mn_real_t d_filtered;  /* output units */
    mn_real_t output;      /* last output (the slew limit's reference), output units */
    /* terms of the last step, output units (telemetry) */
    mn_real_t last_p;
    mn_real_t last_d;
    mn_real_t last_ff;
    bool last_limited;     /* the last output was clamped or slew-limited */
} mn_pid_t;

/* Validate cfg and initialise pid with zero state. On error pid is untouched.
 * MN_ERR_NULL, MN_ERR_NONFINITE, MN_ERR_RANGE (negative gain/limit, out_min >= out_max). */
mn_status_t mn_pid_init(mn_pid_t *pid, const mn_pid_config_t *cfg);

/* Validate cfg and replace the configuration, keeping the state (the integral is clamped to the
 * new integral_max, the last output to the new output range). On error the previous
 * configuration is kept. */
mn_status_t mn_pid_set_config(mn_pid_t *pid, const mn_pid_config_t *cfg);

/* Check a configuration without touching any controller (MN_OK when usable). */
mn_status_t mn_pid_check_config(const mn_pid_config_t *cfg);

/* Clear the integral, the derivative history and filter; the slew limit restarts from
 * output (clamped to the output range; pass 0 for a motor at rest). */
mn_status_t mn_pid_reset(mn_pid_t *pid, mn_real_t output);

/* One control step: setpoint and measurement in rad/s, dt_s > 0 the time since the previous
 * step. Writes the new output to *output. MN_ERR_NULL, MN_ERR_NONFINITE, MN_ERR_RANGE (dt <= 0);
 * on error the state and *output are unchanged. */
mn_status_t mn_pid_step(mn_pid_t *pid, mn_real_t setpoint_radps, mn_real_t measurement_radps,
                        mn_real_t dt_s, mn_real_t *output);

/* ------------------------------------------------------------------------------------------
 * Fixed-point variant of the same law, for the ATmega32 slave's RPM loop (two motors must fit
 * 2,000 cycles; the float step above costs ~3,000-4,000 cycles per motor in avr-libc soft float).
 *
 * Integers with a declared unit cross the interface, not a fixed-point format: speeds are int16
 * counts of speed_lsb_radps (e.g. encoder edges per measurement window), the output is int16
 * counts of output_lsb (e.g. one PWM compare step: output_lsb = 1/TOP in duty). Setpoints arrive
 * in rad/s and are converted once per new setpoint with mn_pidq_speed_lsb().
 *
 * Inside, every term is an int32 in Q(shift) output LSB; shift (<= 16) is chosen at init as large
 * as the gains allow: every scaled gain <= 8191, so a product with an int16 difference stays
 * below 2^28 and the sum of all terms cannot overflow int32 without any per-term saturation.
 * dt is fixed at init. Differences from the float law, all from quantisation:
 *  - each gain is rounded to 1/2^shift output LSB per speed LSB (relative error reported in
 *    gain_error_max; init fails with MN_ERR_RANGE if a non-zero gain rounds to less than 8);
 *  - the derivative low-pass factor alpha = dt/(tau+dt) is rounded to a power of two 2^-d_shift;
 *  - setpoint - measurement and the measurement change saturate at +-32767 LSB;
 *  - the output is rounded to the nearest LSB; |out_min|, |out_max|, kfriction and
 *    integral_max are limited to 8191 LSB.
 * The step has no division and no float; mn_pidq_step is meant for the fast loop, the float
 * mn_pid_step for everything else (SIL, master, Python). Tests compare the two.
 * ------------------------------------------------------------------------------------------ */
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

#endif /* MECANAV_PID_H */
