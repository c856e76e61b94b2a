/* pid_q.c - fixed-point twin of the wheel-speed PID (see mecanav/pid_q.h; the law is that of
 * mecanav/pid.h). The integer primitives are mn_fixed.h's. */
#include "mecanav/pid_q.h"

#include "mn_fixed.h"
#include "mn_math.h"
#include "pid_common.h"

#define Q_OUT_MAX_LSB 8191                 /* 8191 << 16 < 2^29 */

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
    mn_real_t c = mn__round_real(speed_radps / scale->speed_lsb_radps);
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
    /* |w * k| <= 2^15 * 65534 < 2^31 - 2^15: adding half an LSB (2^15) cannot overflow; the
     * floor of the sum / 2^16 is the rounded value. */
    const int32_t p = (int32_t)w_q8radps * (int32_t)k_q16;
    return mn__sat16(mn__shr16_floor(p + INT32_C(32768)));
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
        gq[k] = mn__round_i32(g[k] * one);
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
    mn_real_t db = mn__round_real(cfg->friction_deadband_radps / sl);
    db = db > 32767 ? 32767 : db;

    mn_pidq_t n;
    memset(&n, 0, sizeof n);
    n.shift = shift;
    n.kp_q = (int16_t)gq[0];
    n.ki_q = (int16_t)gq[1];
    n.kd_q = (int16_t)gq[2];
    n.kff_q = (int16_t)gq[3];
    n.kfric_q = mn__round_i32(fric * one);
    n.imax_q = mn__round_i32(imax * one);
    n.out_min_q = mn__round_i32(out_min * one);
    n.out_max_q = mn__round_i32(out_max * one);
    n.max_step_q = mn__round_i32(step * one);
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

/* u (Q(shift), |u| < 2^29) rounded to the nearest output LSB, ties upwards: u + 2^29 is positive,
 * so the shift is an unsigned one. */
static MN__INLINE int16_t out_round(const mn_pidq_t *q, int32_t u)
{
    return (int16_t)((int16_t)(((uint32_t)u + q->round_bias) >> q->shift) - q->round_offset);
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
    q->out_lsb = out_round(q, u);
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
    const int16_t e = mn__sat16((int32_t)setpoint_lsb - measurement_lsb);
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
            const int32_t d_raw = (int32_t)q->kd_q * mn__sat16((int32_t)q->meas_prev - measurement_lsb);
            d = (f & PID_F_DFILT) ? d + mn__shr_trunc(d_raw - d, q->d_shift) : d_raw;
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
    q->out_lsb = out_round(q, u);
    return q->out_lsb;
}
