/* core/src/pid_fixed.c - integer wheel-speed PID (mecanav/pid_fixed.h). */
#include "mecanav/pid_fixed.h"

#include "mn_math.h"

enum {
    Q_F_I = 1u << 0,
    Q_F_D = 1u << 1,
    Q_F_FF = 1u << 2,
    Q_F_FRIC = 1u << 3,
    Q_F_SLEW = 1u << 4
};

#define Q_ONE 65536.0
#define Q_LIMIT 268435456.0 /* 2^28: bound of every product, gain and limit; a sum of the five
                               terms (P, I, D, FF, friction) stays below 5 * 2^28 < 2^31 */

/* Round x (finite) to the nearest integer; *ok = 0 if |x| >= 2^29. */
static int32_t q_round(mn_real_t x, int *ok)
{
    if (!(x < (mn_real_t)Q_LIMIT && x > -(mn_real_t)Q_LIMIT)) {
        *ok = 0;
        return 0;
    }
    return (int32_t)(x >= 0 ? x + MN_R(0.5) : x - MN_R(0.5));
}

/* Gain in Q16 per input unit; rejects a nonzero gain that rounds to 0 or overflows with |e|. */
static int32_t q_gain(mn_real_t g, mn_real_t units, int32_t e_max, int *ok)
{
    int32_t q = q_round(g * units, ok);
    if (g > 0 && q == 0) {
        *ok = 0;
    }
    if ((mn_real_t)(q < 0 ? -q : q) * (mn_real_t)e_max >= (mn_real_t)Q_LIMIT) {
        *ok = 0;
    }
    return q;
}

static int32_t q_clamp(int32_t x, int32_t lo, int32_t hi) { return x < lo ? lo : (x > hi ? hi : x); }

mn_status_t mn_pidq_init(mn_pidq_t *q, const mn_pid_config_t *cfg, mn_real_t dt_s, const mn_pidq_scale_t *scale)
{
    if (q == NULL || cfg == NULL || scale == NULL) {
        return MN_ERR_NULL;
    }
    mn_status_t st = mn_pid_check_config(cfg);
    if (st != MN_OK) {
        return st;
    }
    if (!mn_is_finite(dt_s) || !mn_is_finite(scale->radps_per_unit) || !mn_is_finite(scale->out_per_unit)) {
        return MN_ERR_NONFINITE;
    }
    if (!(dt_s > 0) || !(scale->radps_per_unit > 0) || !(scale->out_per_unit > 0) || scale->input_max <= 0 ||
        scale->input_max > (1L << 24) || (cfg->kd > 0 && cfg->d_filter_tau_s > 0)) {
        return MN_ERR_RANGE;
    }
    /* Q16 output units per input unit = gain [out/(rad/s)] * radps_per_unit / out_per_unit * 2^16 */
    const mn_real_t u = scale->radps_per_unit / scale->out_per_unit * (mn_real_t)Q_ONE;
    const mn_real_t o = (mn_real_t)Q_ONE / scale->out_per_unit; /* Q16 output units per PID unit */
    const int32_t e_max = 2 * scale->input_max;
    int ok = 1;
    mn_pidq_t n = {0};
    n.kp = q_gain(cfg->kp, u, e_max, &ok);
    n.ki_dt = q_gain(cfg->ki * dt_s, u, e_max, &ok);
    n.kd_inv_dt = q_gain(cfg->kd / dt_s, u, e_max, &ok);
    n.kff = q_gain(cfg->kff, u, scale->input_max, &ok);
    n.kfriction = q_round(cfg->kfriction * o, &ok);
    n.deadband = q_round(cfg->friction_deadband_radps / scale->radps_per_unit, &ok);
    n.integral_max = q_round(cfg->integral_max * o, &ok);
    n.out_min = q_round(cfg->out_min * o, &ok);
    n.out_max = q_round(cfg->out_max * o, &ok);
    n.max_step = q_round(cfg->slew_per_s * dt_s * o, &ok);
    if (!ok || !(n.out_min < n.out_max) || (cfg->slew_per_s > 0 && n.max_step == 0)) {
        return MN_ERR_RANGE;
    }
    n.input_max = scale->input_max;
    n.flags = (uint8_t)((cfg->ki > 0 ? Q_F_I : 0) | (cfg->kd > 0 ? Q_F_D : 0) | (cfg->kff > 0 ? Q_F_FF : 0) |
                        (cfg->kfriction > 0 ? Q_F_FRIC : 0) | (cfg->slew_per_s > 0 ? Q_F_SLEW : 0));
    n.output = q_clamp(0, n.out_min, n.out_max);
    *q = n;
    return MN_OK;
}

mn_status_t mn_pidq_reset(mn_pidq_t *q, int32_t output)
{
    if (q == NULL) {
        return MN_ERR_NULL;
    }
    /* output units -> Q16, saturated to the output range */
    int32_t lo = q->out_min >> 16, hi = q->out_max >> 16;
    int32_t o = q_clamp(output, lo - 1, hi + 1);
    q->output = q_clamp((int32_t)(o * 65536L), q->out_min, q->out_max);
    q->integral = 0;
    q->have_prev = false;
    q->meas_prev = 0;
    q->last_limited = false;
    return MN_OK;
}

static int32_t q_limit(const mn_pidq_t *q, int32_t u)
{
    u = q_clamp(u, q->out_min, q->out_max);
    if (q->flags & Q_F_SLEW) {
        int32_t du = u - q->output;
        if (du > q->max_step) {
            u = q->output + q->max_step;
        } else if (du < -q->max_step) {
            u = q->output - q->max_step;
        }
    }
    return u;
}

/* Q16 -> nearest integer output unit (ties away from zero), without shifting negatives. */
static int32_t q_to_units(int32_t x) { return x >= 0 ? (int32_t)((x + 32768L) >> 16) : -(int32_t)((-x + 32768L) >> 16); }

mn_status_t mn_pidq_step(mn_pidq_t *q, int32_t setpoint, int32_t measurement, int32_t *output)
{
    if (q == NULL || output == NULL) {
        return MN_ERR_NULL;
    }
    if (setpoint > q->input_max || setpoint < -q->input_max || measurement > q->input_max ||
        measurement < -q->input_max) {
        return MN_ERR_RANGE;
    }
    const uint8_t f = q->flags;
    const int32_t e = setpoint - measurement;
    const int32_t p = q->kp * e;
    int32_t inc = 0;
    int32_t i_new = q->integral;
    if (f & Q_F_I) {
        inc = q->ki_dt * e;
        i_new = q_clamp(q->integral + inc, -q->integral_max, q->integral_max);
    }
    int32_t d = 0;
    if ((f & Q_F_D) && q->have_prev) {
        d = q->kd_inv_dt * (q->meas_prev - measurement);
    }
    int32_t ff = 0;
    if (f & Q_F_FF) {
        ff = q->kff * setpoint;
    }
    if (f & Q_F_FRIC) {
        if (setpoint > q->deadband) {
            ff += q->kfriction;
        } else if (setpoint < -q->deadband) {
            ff -= q->kfriction;
        }
    }
    const int32_t rest = p + d + ff;
    int32_t u_raw = rest + i_new;
    int32_t u = q_limit(q, u_raw);
    bool limited = u != u_raw;
    if (limited && (f & Q_F_I)) {
        if ((u_raw > u && inc > 0) || (u_raw < u && inc < 0)) {
            i_new = q->integral;
            u_raw = rest + i_new;
            u = q_limit(q, u_raw);
            limited = u != u_raw;
        }
    }
    q->integral = i_new;
    q->meas_prev = measurement;
    q->have_prev = true;
    q->output = u;
    q->last_limited = limited;
    *output = q_to_units(u);
    return MN_OK;
}
