/*
 * mecanav/pid.h - wheel-speed PID controller (the float law: SIL, master, Python; its fixed-point
 * twin mecanav/pid_q.h runs it on the slave).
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

#endif /* MECANAV_PID_H */
