/*
 * mecanav/pid_fixed.h - the wheel-speed PID of pid.h in 32-bit integer arithmetic, for the
 * 8-bit slaves (an AVR has no FPU: the float mn_pid_step costs ~3000 cycles there, measured by
 * `make cycles`; this one ~500, so that two motors fit the 2,000-cycle RPM-loop budget).
 *
 * Same control law and the same configuration struct (mn_pid_config_t) as pid.h, with dt fixed
 * at init, and two differences: no derivative low-pass (d_filter_tau_s must be 0 when kd > 0),
 * and quantisation. Signals are integers in units the caller chooses:
 *   input unit  = `radps_per_unit` rad/s   (e.g. 1/16 encoder count per speed window)
 *   output unit = `out_per_unit` PID output units (e.g. one PWM timer count = 1/800 duty)
 * Internally gains, integral and limits are Q16.16 output units per input unit; every product
 * is int32 x int32 with |result| < 2^28, guaranteed at init from `input_max` (the largest
 * |setpoint| or |measurement| accepted by a step), so the sum of the five terms cannot overflow.
 * In words: each term at the largest error may reach 4096 output units (5 x full scale for a
 * 800-count PWM); a configuration beyond that is rejected. Rounding: the output is the Q16 value rounded
 * to the nearest output unit; each gain is rounded to the nearest 2^-16 output unit per input
 * unit (relative error <= 2^-17 / |gain_q| -- init rejects gains that round to zero).
 *
 * Semantics as pid.h: derivative on measurement (no D on the first step after init/reset),
 * integral in output units clamped to +-integral_max, conditional integration when the output
 * is clamped or slew-limited, feedforward kff * setpoint + kfriction * sign(setpoint) outside
 * the deadband, output clamp then slew limit. Bad input -> error code, state unchanged.
 */
#ifndef MECANAV_PID_FIXED_H
#define MECANAV_PID_FIXED_H

#include "mecanav/mn_types.h"
#include "mecanav/pid.h"

/* Units of the integer signals. */
typedef struct mn_pidq_scale {
    mn_real_t radps_per_unit; /* > 0: rad/s of one input unit (setpoint and measurement) */
    mn_real_t out_per_unit;   /* > 0: PID output units (e.g. duty) of one output unit */
    int32_t input_max;        /* > 0: largest |setpoint|, |measurement| in input units */
} mn_pidq_scale_t;

typedef struct mn_pidq {
    /* Q16.16 output units per input unit (kp, ki*dt, kd/dt, kff) or Q16.16 output units */
    int32_t kp, ki_dt, kd_inv_dt, kff, kfriction;
    int32_t deadband;         /* input units */
    int32_t integral_max, out_min, out_max, max_step;
    int32_t input_max;
    uint8_t flags;            /* active terms */
    /* dynamic state */
    bool have_prev;
    int32_t meas_prev;        /* input units */
    int32_t integral;         /* Q16.16 output units */
    int32_t output;           /* Q16.16 output units (the slew limit's reference) */
    bool last_limited;
} mn_pidq_t;

/* Convert cfg (validated as mn_pid_check_config) for a fixed step dt_s > 0 and the units of
 * scale. MN_ERR_NULL, MN_ERR_NONFINITE, MN_ERR_RANGE (bad cfg, dt or scale; a nonzero gain
 * that rounds to 0 or whose product with 2 * input_max could exceed 2^28; d_filter_tau_s > 0
 * with kd > 0). On error q is untouched. */
mn_status_t mn_pidq_init(mn_pidq_t *q, const mn_pid_config_t *cfg, mn_real_t dt_s, const mn_pidq_scale_t *scale);

/* Clear integral and derivative history; the slew limit restarts from output (output units,
 * clamped to the output range). */
mn_status_t mn_pidq_reset(mn_pidq_t *q, int32_t output);

/* One step: setpoint and measurement in input units (|x| <= input_max, else MN_ERR_RANGE with
 * the state unchanged); *output in output units. */
mn_status_t mn_pidq_step(mn_pidq_t *q, int32_t setpoint, int32_t measurement, int32_t *output);

#endif /* MECANAV_PID_FIXED_H */
