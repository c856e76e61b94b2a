/* pid.c - wheel-speed PID (see mecanav/pid.h for the control law and units). */
#include "mecanav/pid.h"

#include "mn_bits.h"
#include "mn_math.h"
#include "pid_common.h"

static int finite_nonneg(mn_real_t x) { return mn_is_finite(x) && x >= 0; }

mn_status_t mn_pid_check_config(const mn_pid_config_t *cfg)
{
    if (cfg == NULL) {
        return MN_ERR_NULL;
    }
    const mn_real_t all[] = {cfg->kp, cfg->ki, cfg->kd, cfg->kff, cfg->kfriction,
                             cfg->friction_deadband_radps, cfg->d_filter_tau_s, cfg->integral_max,
                             cfg->out_min, cfg->out_max, cfg->slew_per_s};
    for (size_t k = 0; k < sizeof all / sizeof all[0]; ++k) {
        if (!mn_is_finite(all[k])) {
            return MN_ERR_NONFINITE;
        }
    }
    if (!finite_nonneg(cfg->kp) || !finite_nonneg(cfg->ki) || !finite_nonneg(cfg->kd) ||
        !finite_nonneg(cfg->kff) || !finite_nonneg(cfg->kfriction) ||
        !finite_nonneg(cfg->friction_deadband_radps) || !finite_nonneg(cfg->d_filter_tau_s) ||
        !finite_nonneg(cfg->integral_max) || !finite_nonneg(cfg->slew_per_s) ||
        !(cfg->out_min < cfg->out_max)) {
        return MN_ERR_RANGE;
    }
    return MN_OK;
}

static mn_real_t clampr(mn_real_t x, mn_real_t lo, mn_real_t hi)
{
    if (x > hi) {
        return hi;
    }
    if (x < lo) {
        return lo;
    }
    return x;
}

static void apply_config(mn_pid_t *pid, const mn_pid_config_t *cfg)
{
    pid->cfg = *cfg;
    uint8_t f = 0;
    if (cfg->ki > 0) {
        f |= PID_F_I;
    }
    if (cfg->kd > 0) {
        f |= PID_F_D;
        if (cfg->d_filter_tau_s > 0) {
            f |= PID_F_DFILT;
        }
    }
    if (cfg->kff > 0) {
        f |= PID_F_FF;
    }
    if (cfg->kfriction > 0) {
        f |= PID_F_FRIC;
    }
    if (cfg->slew_per_s > 0) {
        f |= PID_F_SLEW;
    }
    pid->flags = f;
    pid->dt_cached_s = 0; /* coefficients recomputed on the next step */
}

mn_status_t mn_pid_init(mn_pid_t *pid, const mn_pid_config_t *cfg)
{
    if (pid == NULL) {
        return MN_ERR_NULL;
    }
    mn_status_t st = mn_pid_check_config(cfg);
    if (st != MN_OK) {
        return st;
    }
    apply_config(pid, cfg);
    pid->ki_dt = 0;
    pid->kd_inv_dt = 0;
    pid->alpha = 1;
    pid->max_step = 0;
    pid->have_prev = false;
    pid->meas_prev_radps = 0;
    pid->integral = 0;
    pid->d_filtered = 0;
    pid->output = clampr(0, cfg->out_min, cfg->out_max);
    pid->last_p = 0;
    pid->last_d = 0;
    pid->last_ff = 0;
    pid->last_limited = false;
    return MN_OK;
}

mn_status_t mn_pid_set_config(mn_pid_t *pid, const mn_pid_config_t *cfg)
{
    if (pid == NULL) {
        return MN_ERR_NULL;
    }
    mn_status_t st = mn_pid_check_config(cfg);
    if (st != MN_OK) {
        return st;
    }
    apply_config(pid, cfg);
    pid->integral = (pid->flags & PID_F_I) ? clampr(pid->integral, -cfg->integral_max, cfg->integral_max) : 0;
    pid->output = clampr(pid->output, cfg->out_min, cfg->out_max);
    if (!(pid->flags & PID_F_D)) {
        pid->d_filtered = 0;
    }
    return MN_OK;
}

mn_status_t mn_pid_reset(mn_pid_t *pid, mn_real_t output)
{
    if (pid == NULL) {
        return MN_ERR_NULL;
    }
    if (!mn_is_finite(output)) {
        return MN_ERR_NONFINITE;
    }
    pid->have_prev = false;
    pid->meas_prev_radps = 0;
    pid->integral = 0;
    pid->d_filtered = 0;
    pid->output = clampr(output, pid->cfg.out_min, pid->cfg.out_max);
    pid->last_p = 0;
    pid->last_d = 0;
    pid->last_ff = 0;
    pid->last_limited = false;
    return MN_OK;
}

/* Output clamp, then slew limit relative to the previous output. */
static mn_real_t limit_output(const mn_pid_t *pid, mn_real_t u)
{
    u = clampr(u, pid->cfg.out_min, pid->cfg.out_max);
    if (pid->flags & PID_F_SLEW) {
        mn_real_t du = u - pid->output;
        if (du > pid->max_step) {
            u = pid->output + pid->max_step;
        } else if (du < -pid->max_step) {
            u = pid->output - pid->max_step;
        }
    }
    return u;
}

mn_status_t mn_pid_step(mn_pid_t *pid, mn_real_t setpoint_radps, mn_real_t measurement_radps,
                        mn_real_t dt_s, mn_real_t *output)
{
    if (pid == NULL || output == NULL) {
        return MN_ERR_NULL;
    }
    const mn_real_bits_t dt_bits = mn_bits(dt_s);
    if (!mn_bits_finite(mn_bits(setpoint_radps)) || !mn_bits_finite(mn_bits(measurement_radps))) {
        return MN_ERR_NONFINITE;
    }
    if (dt_bits != mn_bits(pid->dt_cached_s) || mn_bits_zero(dt_bits)) {
        /* New dt (first step, or the caller's period changed): validate it and precompute the
         * per-dt coefficients. This is the only place with divisions. */
        if (!mn_bits_finite(dt_bits)) {
            return MN_ERR_NONFINITE;
        }
        if (!(dt_s > 0)) {
            return MN_ERR_RANGE;
        }
        const mn_real_t inv_dt = 1 / dt_s;
        const mn_real_t kd_inv_dt = pid->cfg.kd * inv_dt;
        const mn_real_t ki_dt = pid->cfg.ki * dt_s;
        const mn_real_t max_step = pid->cfg.slew_per_s * dt_s;
        if (!mn_is_finite(kd_inv_dt) || !mn_is_finite(ki_dt) || !mn_is_finite(max_step)) {
            return MN_ERR_RANGE; /* dt so small (or large) that a coefficient overflows */
        }
        pid->kd_inv_dt = kd_inv_dt;
        pid->ki_dt = ki_dt;
        pid->alpha = (pid->flags & PID_F_DFILT) ? dt_s / (pid->cfg.d_filter_tau_s + dt_s) : 1;
        pid->max_step = max_step;
        pid->dt_cached_s = dt_s;
    }
    const uint8_t f = pid->flags;

    const mn_real_t e = setpoint_radps - measurement_radps;
    if (!mn_bits_finite(mn_bits(e))) {
        return MN_ERR_RANGE; /* |setpoint - measurement| overflows */
    }
    const mn_real_t p = pid->cfg.kp * e;

    mn_real_t inc = 0;
    mn_real_t i_new = pid->integral;
    if (f & PID_F_I) {
        inc = pid->ki_dt * e;
        i_new = clampr(pid->integral + inc, -pid->cfg.integral_max, pid->cfg.integral_max);
    }

    mn_real_t d = pid->d_filtered;
    if ((f & PID_F_D) && pid->have_prev) {
        const mn_real_t d_raw = pid->kd_inv_dt * (pid->meas_prev_radps - measurement_radps);
        d = (f & PID_F_DFILT) ? d + pid->alpha * (d_raw - d) : d_raw;
    }

    mn_real_t ff = 0;
    if (f & PID_F_FF) {
        ff = pid->cfg.kff * setpoint_radps;
    }
    if (f & PID_F_FRIC) {
        if (setpoint_radps > pid->cfg.friction_deadband_radps) {
            ff += pid->cfg.kfriction;
        } else if (setpoint_radps < -pid->cfg.friction_deadband_radps) {
            ff -= pid->cfg.kfriction;
        }
    }

    const mn_real_t rest = p + d + ff;
    mn_real_t u_raw = rest + i_new;
    mn_real_t u = limit_output(pid, u_raw);
    bool limited = !(u == u_raw);
    if (limited && (f & PID_F_I)) {
        /* Conditional integration: drop an increment that pushes into the active limit. */
        if ((u_raw > u && inc > 0) || (u_raw < u && inc < 0)) {
            i_new = pid->integral;
            u_raw = rest + i_new;
            u = limit_output(pid, u_raw);
            limited = !(u == u_raw);
        }
    }

    if (!mn_bits_finite(mn_bits(u)) || !mn_bits_finite(mn_bits(i_new)) || !mn_bits_finite(mn_bits(d))) {
        return MN_ERR_RANGE; /* finite inputs so large that a term overflowed: state unchanged */
    }
    pid->integral = i_new;
    pid->d_filtered = d;
    pid->meas_prev_radps = measurement_radps;
    pid->have_prev = true;
    pid->output = u;
    pid->last_p = p;
    pid->last_d = d;
    pid->last_ff = ff;
    pid->last_limited = limited;
    *output = u;
    return MN_OK;
}
