/* pid.c - wheel-speed PID (see mecanav/pid.h for the control law and units). */
#include "mecanav/pid.h"

#include "mn_bits.h"
#include "mn_math.h"

enum {
    PID_F_I = 1u << 0,        /* ki > 0 */
    PID_F_D = 1u << 1,        /* kd > 0 */
    PID_F_DFILT = 1u << 2,    /* derivative low-pass on */
    PID_F_FF = 1u << 3,       /* kff > 0 */
    PID_F_FRIC = 1u << 4,     /* kfriction > 0 */
    PID_F_SLEW = 1u << 5      /* slew limit on */
};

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

/* ---- fixed-point variant (see mecanav/pid.h) ---------------------------------------------- */

#define Q_OUT_MAX_LSB 8191                 /* 8191 << 16 < 2^29 */

static int16_t sat16(int32_t x)
{
    if (x > 32767) {
        return 32767;
    }
    if (x < -32767) {
        return -32767;
    }
    return (int16_t)x;
}

/* Arithmetic right shift that does not rely on implementation-defined signed shifts
 * (rounds toward zero for negative values). */
static int32_t asr32(int32_t x, uint8_t k)
{
    return x >= 0 ? (int32_t)((uint32_t)x >> k) : -(int32_t)((uint32_t)(-x) >> k);
}

static mn_real_t round_half_away(mn_real_t x) { return x >= 0 ? x + MN_R(0.5) : x - MN_R(0.5); }

mn_status_t mn_pidq_speed_lsb(const mn_pidq_scale_t *scale, mn_real_t speed_radps, int16_t *lsb)
{
    if (scale == NULL || lsb == NULL) {
        return MN_ERR_NULL;
    }
    if (!mn_is_finite(speed_radps) || !mn_is_finite(scale->speed_lsb_radps)) {
        return MN_ERR_NONFINITE;
    }
    if (!(scale->speed_lsb_radps > 0)) {
        return MN_ERR_RANGE;
    }
    mn_real_t c = round_half_away(speed_radps / scale->speed_lsb_radps);
    if (c > 32767) {
        c = 32767;
    } else if (c < -32767) {
        c = -32767;
    }
    *lsb = (int16_t)c;
    return MN_OK;
}

mn_status_t mn_pidq_q8_factor(const mn_pidq_scale_t *scale, uint16_t *k_q16)
{
    if (scale == NULL || k_q16 == NULL) {
        return MN_ERR_NULL;
    }
    if (!mn_is_finite(scale->speed_lsb_radps)) {
        return MN_ERR_NONFINITE;
    }
    if (!(scale->speed_lsb_radps > 0)) {
        return MN_ERR_RANGE;
    }
    /* 256 / speed_lsb: speed LSB per rad/s times 2^-8 rad/s, in Q16 (2^16 * 2^-8 = 2^8) */
    const mn_real_t k = MN_R(256.0) / scale->speed_lsb_radps + MN_R(0.5);
    if (!(k < MN_R(65535.0))) {
        return MN_ERR_RANGE; /* also an infinite quotient of a denormal speed_lsb */
    }
    *k_q16 = (uint16_t)k;
    return MN_OK;
}

int16_t mn_pidq_q8_to_lsb(uint16_t k_q16, int16_t w_q8radps)
{
    /* |w * k| <= 2^15 * 65534 < 2^31 - 2^15: adding half an LSB (2^15) cannot overflow. The
     * offset 2^31 makes the value non-negative so the rounding shift is an unsigned one. */
    const int32_t p = (int32_t)w_q8radps * (int32_t)k_q16;
    const uint32_t u = (uint32_t)p + 0x80008000UL; /* 2^31 + 2^15, modulo 2^32 */
    int32_t lsb = (int32_t)(u >> 16) - 32768;
    if (lsb > 32767) {
        lsb = 32767;
    } else if (lsb < -32767) {
        lsb = -32767;
    }
    return (int16_t)lsb;
}

mn_status_t mn_pidq_init(mn_pidq_t *q, const mn_pid_config_t *cfg, const mn_pidq_scale_t *scale, mn_real_t dt_s)
{
    if (q == NULL || cfg == NULL || scale == NULL) {
        return MN_ERR_NULL;
    }
    mn_status_t st = mn_pid_check_config(cfg);
    if (st != MN_OK) {
        return st;
    }
    if (!mn_is_finite(scale->speed_lsb_radps) || !mn_is_finite(scale->output_lsb) || !mn_is_finite(dt_s)) {
        return MN_ERR_NONFINITE;
    }
    if (!(scale->speed_lsb_radps > 0) || !(scale->output_lsb > 0) || !(dt_s > 0)) {
        return MN_ERR_RANGE;
    }
    const mn_real_t sl = scale->speed_lsb_radps, inv_ol = 1 / scale->output_lsb;
    /* gains in output LSB per speed LSB */
    const mn_real_t g[4] = {cfg->kp * sl * inv_ol, cfg->ki * dt_s * sl * inv_ol, cfg->kd / dt_s * sl * inv_ol,
                            cfg->kff * sl * inv_ol};
    const mn_real_t out_min = cfg->out_min * inv_ol, out_max = cfg->out_max * inv_ol;
    if (!(out_min >= -Q_OUT_MAX_LSB && out_max <= Q_OUT_MAX_LSB)) {
        return MN_ERR_RANGE;
    }
    mn_real_t gmax = 0;
    for (int k = 0; k < 4; ++k) {
        if (!mn_is_finite(g[k])) {
            return MN_ERR_RANGE;
        }
        if (g[k] > gmax) {
            gmax = g[k];
        }
    }
    uint8_t shift = 16;
    while (shift > 0 && gmax * (mn_real_t)(1L << shift) > 8191) {
        shift--;
    }
    if (gmax > 8191) {
        return MN_ERR_RANGE;
    }
    const mn_real_t one = (mn_real_t)(1L << shift);
    int32_t gq[4];
    mn_real_t err_max = 0;
    for (int k = 0; k < 4; ++k) {
        gq[k] = (int32_t)round_half_away(g[k] * one);
        if (g[k] > 0) {
            if (gq[k] < 8) {
                return MN_ERR_RANGE; /* gain below the resolution: > 6 % rounding error */
            }
            mn_real_t e = ((mn_real_t)gq[k] / one - g[k]) / g[k];
            e = e < 0 ? -e : e;
            if (e > err_max) {
                err_max = e;
            }
        }
    }
    mn_real_t fric = cfg->kfriction * inv_ol, imax = cfg->integral_max * inv_ol;
    mn_real_t step = cfg->slew_per_s * dt_s * inv_ol;
    fric = fric > Q_OUT_MAX_LSB ? Q_OUT_MAX_LSB : fric;
    imax = imax > Q_OUT_MAX_LSB ? Q_OUT_MAX_LSB : imax;
    step = step > 2 * Q_OUT_MAX_LSB ? 2 * Q_OUT_MAX_LSB : step;
    mn_real_t db = round_half_away(cfg->friction_deadband_radps / sl);
    db = db > 32767 ? 32767 : db;

    mn_pidq_t n;
    memset(&n, 0, sizeof n);
    n.shift = shift;
    n.kp_q = (int16_t)gq[0];
    n.ki_q = (int16_t)gq[1];
    n.kd_q = (int16_t)gq[2];
    n.kff_q = (int16_t)gq[3];
    n.kfric_q = (int32_t)round_half_away(fric * one);
    n.imax_q = (int32_t)round_half_away(imax * one);
    n.out_min_q = (int32_t)round_half_away(out_min * one);
    n.out_max_q = (int32_t)round_half_away(out_max * one);
    n.max_step_q = (int32_t)round_half_away(step * one);
    n.deadband_lsb = (int16_t)db;
    n.gain_error_max = err_max;
    uint8_t f = 0;
    f |= n.ki_q > 0 ? PID_F_I : 0;
    f |= n.kd_q > 0 ? PID_F_D : 0;
    f |= n.kff_q > 0 ? PID_F_FF : 0;
    f |= n.kfric_q > 0 ? PID_F_FRIC : 0;
    f |= (cfg->slew_per_s > 0) ? PID_F_SLEW : 0;
    if (cfg->slew_per_s > 0 && n.max_step_q < 1) {
        n.max_step_q = 1;
    }
    if ((f & PID_F_D) && cfg->d_filter_tau_s > 0) {
        /* alpha = dt / (tau + dt) -> nearest power of two 2^-k, k >= 1 */
        const mn_real_t ratio = (cfg->d_filter_tau_s + dt_s) / dt_s; /* 1 / alpha */
        uint8_t k = 1;
        while (k < 15 && (mn_real_t)(1L << k) * MN_R(1.41421356) < ratio) {
            k++;
        }
        n.d_shift = k;
        f |= PID_F_DFILT;
    }
    n.flags = f;
    n.round_bias = ((uint32_t)1 << 29) + (shift ? (uint32_t)1 << (shift - 1) : 0);
    n.round_offset = (int16_t)((uint32_t)1 << (29 - shift));
    *q = n;
    return mn_pidq_reset(q, 0);
}

mn_status_t mn_pidq_reset(mn_pidq_t *q, int16_t output_lsb)
{
    if (q == NULL) {
        return MN_ERR_NULL;
    }
    int32_t u = (int32_t)output_lsb * ((int32_t)1 << q->shift);
    u = u > q->out_max_q ? q->out_max_q : u;
    u = u < q->out_min_q ? q->out_min_q : u;
    q->have_prev = false;
    q->meas_prev = 0;
    q->integral_q = 0;
    q->d_q = 0;
    q->out_q = u;
    q->out_lsb = (int16_t)((int16_t)(((uint32_t)u + q->round_bias) >> q->shift) - q->round_offset);
    return MN_OK;
}

static int32_t q_limit(const mn_pidq_t *q, int32_t u)
{
    if (u > q->out_max_q) {
        u = q->out_max_q;
    } else if (u < q->out_min_q) {
        u = q->out_min_q;
    }
    if (q->flags & PID_F_SLEW) {
        const int32_t du = u - q->out_q;
        if (du > q->max_step_q) {
            u = q->out_q + q->max_step_q;
        } else if (du < -q->max_step_q) {
            u = q->out_q - q->max_step_q;
        }
    }
    return u;
}

int16_t mn_pidq_step(mn_pidq_t *q, int16_t setpoint_lsb, int16_t measurement_lsb)
{
    /* Bounds (gains <= 8191, int16 operands): each product < 2^28, kfric, integral <= 2^29, so
     * P + FF + fric + D + I < 2^31 with no saturation on the way. */
    const uint8_t f = q->flags;
    const int16_t e = sat16((int32_t)setpoint_lsb - measurement_lsb);
    int32_t rest = (int32_t)q->kp_q * e; /* int16 x int16 -> int32: one widening multiply */
    if (f & PID_F_FF) {
        rest += (int32_t)q->kff_q * setpoint_lsb;
    }
    if (f & PID_F_FRIC) {
        if (setpoint_lsb > q->deadband_lsb) {
            rest += q->kfric_q;
        } else if (setpoint_lsb < -q->deadband_lsb) {
            rest -= q->kfric_q;
        }
    }
    if (f & PID_F_D) {
        int32_t d = q->d_q;
        if (q->have_prev) {
            const int32_t d_raw = (int32_t)q->kd_q * sat16((int32_t)q->meas_prev - measurement_lsb);
            d = (f & PID_F_DFILT) ? d + asr32(d_raw - d, q->d_shift) : d_raw;
        }
        q->d_q = d;
        rest += d;
    }
    int32_t inc = 0, i_new = q->integral_q;
    if (f & PID_F_I) {
        inc = (int32_t)q->ki_q * e;
        i_new += inc;
        if (i_new > q->imax_q) {
            i_new = q->imax_q;
        } else if (i_new < -q->imax_q) {
            i_new = -q->imax_q;
        }
    }
    int32_t u_raw = rest + i_new;
    int32_t u = q_limit(q, u_raw);
    if (u != u_raw && ((u_raw > u && inc > 0) || (u_raw < u && inc < 0))) {
        i_new = q->integral_q; /* conditional integration, as in the float law */
        u = q_limit(q, rest + i_new);
    }
    q->integral_q = i_new;
    q->meas_prev = measurement_lsb;
    q->have_prev = true;
    q->out_q = u;
    /* round to nearest: u + 2^29 is positive, so the shift is an unsigned one */
    q->out_lsb = (int16_t)((int16_t)(((uint32_t)u + q->round_bias) >> q->shift) - q->round_offset);
    return q->out_lsb;
}
