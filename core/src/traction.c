/* traction.c - slip-limited wheel loop and grip estimate (the laws are in mecanav/traction.h). */
#include "mecanav/traction.h"

#include "mn_math.h"

#define Q8 256

static int in_range(mn_real_t x, mn_real_t lo, mn_real_t hi) { return x >= lo && x <= hi; }

mn_status_t mn_trc_check_config(const mn_trc_config_t *c)
{
    if (c == NULL) {
        return MN_ERR_NULL;
    }
    const mn_real_t r[] = {c->wheel_inertia_kgm2, c->mass_share_kg, c->wheel_radius_m, c->torque_per_duty_nm, c->brake_torque_ratio,
                           c->emf_duty_per_radps, c->current_limit_duty, c->friction_duty, c->slip_margin, c->grip_use,
                           c->release_per_s, c->min_torque_duty, c->speed_lsb_radps, c->duty_lsb, c->dt_s};
    for (size_t k = 0; k < sizeof r / sizeof r[0]; ++k) {
        if (!mn_is_finite(r[k])) {
            return MN_ERR_NONFINITE;
        }
    }
    if (!(c->wheel_inertia_kgm2 > 0) || !(c->mass_share_kg > 0) || !(c->wheel_radius_m > 0) ||
        !(c->torque_per_duty_nm > 0) || !in_range(c->brake_torque_ratio, MN_R(1.0), MN_R(3.0)) || !(c->emf_duty_per_radps > 0) || !(c->current_limit_duty > 0) ||
        c->current_limit_duty > 1 || !in_range(c->friction_duty, 0, MN_R(0.2)) || !in_range(c->slip_margin, MN_R(0.05), MN_R(3.0)) ||
        !in_range(c->grip_use, MN_R(0.3), MN_R(1.0)) || !in_range(c->release_per_s, MN_R(0.01), MN_R(100.0)) ||
        !in_range(c->min_torque_duty, 0, MN_R(0.5)) ||
        !(c->speed_lsb_radps > 0) || !(c->duty_lsb > 0) || c->duty_lsb > MN_R(0.1) || !(c->dt_s > 0) ||
        c->dt_s > MN_R(0.1)) {
        return MN_ERR_RANGE;
    }
    return MN_OK;
}

mn_status_t mn_trc_config_robot(mn_trc_config_t *cfg, const mn_trc_robot_t *r)
{
    if (cfg == NULL || r == NULL) {
        return MN_ERR_NULL;
    }
    const mn_real_t v[] = {r->mass_kg, r->wheel_radius_m, r->wheel_inertia_kgm2, r->rotor_inertia_kgm2,
                           r->gear_inertia_kgm2, r->gear_ratio, r->gear_efficiency, r->kt_nm_per_a, r->kv_rpm_per_v,
                           r->motor_resistance_ohm, r->switch_resistance_ohm, r->supply_v, r->current_limit_a,
                           r->no_load_current_a, r->rolling_resistance};
    for (size_t k = 0; k < sizeof v / sizeof v[0]; ++k) {
        if (!mn_is_finite(v[k])) {
            return MN_ERR_NONFINITE;
        }
        if (!(v[k] > 0) && k < 13) {
            return MN_ERR_RANGE;
        }
        if (v[k] < 0) {
            return MN_ERR_RANGE;
        }
    }
    if (r->gear_efficiency > 1) {
        return MN_ERR_RANGE;
    }
    const mn_real_t n = r->gear_ratio;
    const mn_real_t r_total = r->motor_resistance_ohm + 2 * r->switch_resistance_ohm;
    const mn_real_t kv_radps_per_v = r->kv_rpm_per_v * (MN_R(2.0) * MN_PI / MN_R(60.0));
    cfg->wheel_inertia_kgm2 = r->wheel_inertia_kgm2 + (r->rotor_inertia_kgm2 + r->gear_inertia_kgm2) * n * n;
    cfg->mass_share_kg = r->mass_kg / 4;
    cfg->wheel_radius_m = r->wheel_radius_m;
    cfg->torque_per_duty_nm = n * r->gear_efficiency * r->kt_nm_per_a * r->supply_v / r_total;
    cfg->brake_torque_ratio = (2 - r->gear_efficiency) / r->gear_efficiency;
    cfg->emf_duty_per_radps = n / (kv_radps_per_v * r->supply_v);
    const mn_real_t lim = r->current_limit_a * r_total / r->supply_v;
    cfg->current_limit_duty = lim > 1 ? MN_R(1.0) : lim;
    cfg->friction_duty = r->no_load_current_a * r_total / r->supply_v +
                         r->rolling_resistance * r->mass_kg * MN_R(9.80665) / 4 * r->wheel_radius_m / cfg->torque_per_duty_nm;
    return MN_OK;
}

mn_status_t mn_trc_init(mn_trc_t *t, const mn_trc_config_t *c)
{
    if (t == NULL) {
        return MN_ERR_NULL;
    }
    const mn_status_t st = mn_trc_check_config(c);
    if (st != MN_OK) {
        return st;
    }
    const mn_real_t mr2 = c->mass_share_kg * c->wheel_radius_m * c->wheel_radius_m;
    const mn_real_t j_th = c->wheel_inertia_kgm2 + mr2 / (1 + c->slip_margin);
    const mn_real_t tf_s = (mn_real_t)(1u << MN_TRC_FILTER_LOG2) * c->dt_s;
    /* alpha = (L w - L^2 w) speed_lsb / T (rad/s^2 per speed LSB); to duty LSB through J / K_tau */
    const mn_real_t alpha_per_lsb = c->speed_lsb_radps / tf_s;
    const mn_real_t c_th = j_th / c->torque_per_duty_nm * alpha_per_lsb / c->duty_lsb;
    const mn_real_t c_w = c->wheel_inertia_kgm2 / c->torque_per_duty_nm * alpha_per_lsb / c->duty_lsb;
    const mn_real_t ke = c->emf_duty_per_radps * c->speed_lsb_radps / c->duty_lsb;
    const mn_real_t du_lim = c->current_limit_duty / c->duty_lsb;
    const mn_real_t fric = c->friction_duty / c->duty_lsb;
    if (!(ke * 65536 < MN_R(65535.0)) || !(ke * 65536 >= MN_R(16.0)) || !(c_th * 1024 < MN_R(32767.0)) ||
        !(c_th * 1024 >= MN_R(8.0)) || !(du_lim + fric < MN_R(250.0)) ||
        !(c->min_torque_duty / c->duty_lsb < MN_R(250.0))) {
        return MN_ERR_RANGE; /* units the integer step cannot carry */
    }
    mn_trc_t n;
    n.ke_q16 = (uint16_t)(ke * 65536 + MN_R(0.5));
    n.c_th_q10 = (int16_t)(c_th * 1024 + MN_R(0.5));
    n.c_w_q10 = (int16_t)(c_w * 1024 + MN_R(0.5));
    const mn_real_t c_thl = (c->wheel_inertia_kgm2 + mr2 / (1 + 3 * c->slip_margin)) / c->torque_per_duty_nm *
                            alpha_per_lsb / c->duty_lsb;
    n.c_thl_q10 = (int16_t)(c_thl * 1024 + MN_R(0.5));
    n.c_thl_b_q10 = (int16_t)(c_thl / c->brake_torque_ratio * 1024 + MN_R(0.5));
    n.c_th_b_q10 = (int16_t)(c_th / c->brake_torque_ratio * 1024 + MN_R(0.5));
    n.c_w_b_q10 = (int16_t)(c_w / c->brake_torque_ratio * 1024 + MN_R(0.5));
    n.c_g_q8 = (int16_t)(c->grip_use * Q8 + MN_R(0.5));
    n.du_lim = (int16_t)(du_lim + MN_R(0.5));
    n.fric = (int16_t)(fric + MN_R(0.5));
    n.du_lim_q6 = (int16_t)(n.du_lim * 64);
    n.du_min_q6 = (int16_t)(c->min_torque_duty / c->duty_lsb * 64 + MN_R(0.5));
    n.release_q6 = (int16_t)(c->release_per_s * c->dt_s / c->duty_lsb * 64 + MN_R(0.5));
    if (n.release_q6 < 1) {
        n.release_q6 = 1;
    }
    n.latched = 0;
    n.slip_ticks = 0;
    *t = n;
    return mn_trc_reset(t, 0);
}

mn_status_t mn_trc_reset(mn_trc_t *t, int16_t duty_lsb)
{
    if (t == NULL) {
        return MN_ERR_NULL;
    }
    t->primed = false;
    t->limited = false;
    t->u_prev = duty_lsb;
    t->w_prev = 0;
    t->h_q4 = t->z_q4 = 0;
    t->d1_q6 = t->f_q6 = 0;
    t->cap_pos_q6 = t->du_lim_q6;
    t->cap_neg_q6 = t->du_lim_q6;
    t->slip = 0;
    return MN_OK;
}

static int16_t sat16(int32_t x) { return (int16_t)(x > 32767 ? 32767 : (x < -32767 ? -32767 : x)); }

/* y + (x - y) / 2^MN_TRC_FILTER_LOG2 in int16: |x|, |y| <= 16383 (every caller's state), so the
 * difference fits */
static int16_t filt(int16_t y, int16_t x) { return (int16_t)(y + ((int16_t)(x - y) >> MN_TRC_FILTER_LOG2)); }

#define H_MAX 16383 /* |w - L w| in speed LSB Q4 (1,024 speed LSB: far above any wheel's) */

int16_t mn_trc_step(mn_trc_t *t, int16_t duty_request_lsb, int16_t speed_in_lsb)
{
    /* |speed| <= 16383 keeps every int16 difference below in range (an RPM loop's speed is far
     * below: the slave's 56 rad/s limit is 4,375 of its LSB) */
    const int16_t speed_lsb = speed_in_lsb > 16383 ? 16383 : (speed_in_lsb < -16383 ? -16383 : speed_in_lsb);
    /* back-EMF duty: |speed| * ke_q16 < 2^31 */
    const int16_t emf = (int16_t)(((int32_t)speed_lsb * (int32_t)t->ke_q16) >> 16);
    int16_t du = (int16_t)(t->u_prev - emf);
    du = du > t->du_lim ? t->du_lim : (du < -t->du_lim ? (int16_t)-t->du_lim : du);
    du = (int16_t)(du - (speed_lsb > 0 ? t->fric : (speed_lsb < 0 ? -t->fric : 0))); /* friction opposes the motion */
    if (!t->primed) {
        t->w_prev = speed_lsb;
        t->d1_q6 = t->f_q6 = (int16_t)(du * 64);
        t->primed = true;
    }
    /* speed: h = w - L w from the increments, h_k = (15/16)(h_{k-1} + w_k - w_{k-1}); z = L h */
    int16_t dv = (int16_t)(speed_lsb - t->w_prev);
    dv = dv > 512 ? 512 : (dv < -512 ? -512 : dv);
    t->w_prev = speed_lsb;
    int16_t hs = (int16_t)(t->h_q4 + dv * 16); /* |h| <= H_MAX, |16 dv| <= 8192 */
    hs = (int16_t)(hs - (hs >> MN_TRC_FILTER_LOG2));
    const int16_t h = hs > H_MAX ? H_MAX : (hs < -H_MAX ? -H_MAX : hs);
    const int16_t z = filt(t->z_q4, h);
    t->h_q4 = h;
    t->z_q4 = z;
    /* duty above back-EMF: L and L^2 */
    const int16_t d1 = filt(t->d1_q6, (int16_t)(du * 64));
    const int16_t f = filt(t->f_q6, d1);
    t->d1_q6 = d1;
    t->f_q6 = f;
    /* braking (torque against the motion) moves the wheel harder per duty: the gear's loss helps */
    const bool braking = speed_lsb != 0 && ((f < 0) == (speed_lsb > 0));
    /* (J / K_tau) alpha: Q10 x Q4 = Q14 -> Q6 duty LSB; while a cap holds the wheel the stricter
     * threshold (a wheel held below its share is moved by the others: it looks like a slip) */
    const int16_t c_th = t->limited ? (braking ? t->c_thl_b_q10 : t->c_thl_q10) : (braking ? t->c_th_b_q10 : t->c_th_q10);
    const int32_t a_th = ((int32_t)c_th * z) >> 8;
    uint8_t slip = 0;
    if (f > t->du_min_q6 && a_th > f) {
        slip = MN_TRC_SLIP_POS;
    } else if (f < -t->du_min_q6 && a_th < f) {
        slip = MN_TRC_SLIP_NEG;
    }
    int16_t cp = t->cap_pos_q6, cn = t->cap_neg_q6;
    if (slip) {
        /* the floor's torque while slipping; the cap keeps grip_use of it */
        int32_t ground = (int32_t)f - (((int32_t)(braking ? t->c_w_b_q10 : t->c_w_q10) * z) >> 8);
        ground = ground < 0 ? -ground : ground;
        int32_t cap = (sat16(ground) * (int32_t)t->c_g_q8) >> 8;
        cap = cap < t->du_min_q6 ? t->du_min_q6 : cap;
        if (slip == MN_TRC_SLIP_POS) {
            cp = cap < cp ? (int16_t)cap : cp;
            cn = (int16_t)(cn + t->release_q6);
        } else {
            cn = cap < cn ? (int16_t)cap : cn;
            cp = (int16_t)(cp + t->release_q6);
        }
        slip |= ((slip == MN_TRC_SLIP_POS) == (speed_lsb >= 0)) ? MN_TRC_SLIP_DRIVE : MN_TRC_SLIP_BRAKE;
        if (t->slip_ticks != 0xFFFFu) {
            t->slip_ticks++;
        }
    } else {
        cp = (int16_t)(cp + t->release_q6);
        cn = (int16_t)(cn + t->release_q6);
    }
    cp = cp > t->du_lim_q6 ? t->du_lim_q6 : cp;
    cn = cn > t->du_lim_q6 ? t->du_lim_q6 : cn;
    t->cap_pos_q6 = cp;
    t->cap_neg_q6 = cn;
    t->slip = slip;
    t->latched |= slip;
    /* the request within back-EMF - cap(-) .. + cap(+) */
    const int16_t hi = (int16_t)(emf + (cp >> 6));
    const int16_t lo = (int16_t)(emf - (cn >> 6));
    int16_t u = duty_request_lsb;
    u = u > hi ? hi : (u < lo ? lo : u);
    t->limited = u != duty_request_lsb;
    t->u_prev = u;
    return u;
}

uint8_t mn_trc_take_events(mn_trc_t *t)
{
    if (t == NULL) {
        return 0;
    }
    const uint8_t e = t->latched;
    t->latched = 0;
    return e;
}

/* ---- grip estimate ------------------------------------------------------------------------- */

mn_status_t mn_grip_check_config(const mn_grip_config_t *c)
{
    if (c == NULL) {
        return MN_ERR_NULL;
    }
    if (!mn_is_finite(c->a_max_mps2) || !mn_is_finite(c->a_min_mps2) || !mn_is_finite(c->backoff) ||
        !mn_is_finite(c->recover_mps2_per_s) || !mn_is_finite(c->hold_s)) {
        return MN_ERR_NONFINITE;
    }
    if (!(c->a_max_mps2 > 0) || !(c->a_min_mps2 > 0) || c->a_min_mps2 > c->a_max_mps2 ||
        !in_range(c->backoff, MN_R(0.3), MN_R(0.95)) || !in_range(c->recover_mps2_per_s, 0, MN_R(100.0)) ||
        !in_range(c->hold_s, MN_R(0.01), MN_R(10.0))) {
        return MN_ERR_RANGE;
    }
    return MN_OK;
}

mn_status_t mn_grip_init(mn_grip_t *g, const mn_grip_config_t *cfg)
{
    if (g == NULL) {
        return MN_ERR_NULL;
    }
    const mn_status_t st = mn_grip_check_config(cfg);
    if (st != MN_OK) {
        return st;
    }
    g->cfg = *cfg;
    g->a_grip_mps2 = cfg->a_max_mps2;
    g->since_slip_s = cfg->hold_s;
    g->since_cut_s = cfg->hold_s;
    g->mu_est = cfg->a_max_mps2 / MN_GRIP_STRAIGHT_PER_MU_MPS2;
    g->episodes = 0;
    g->a_meas_mps2 = 0;
    for (int i = 0; i < MN_GRIP_WINDOW; ++i) {
        g->vx_hist[i] = g->vy_hist[i] = 0;
    }
    g->hist_pos = 0;
    g->hist_n = 0;
    return MN_OK;
}

mn_status_t mn_grip_update(mn_grip_t *g, bool slip, mn_real_t vx_mps, mn_real_t vy_mps, mn_real_t dt_s)
{
    if (g == NULL) {
        return MN_ERR_NULL;
    }
    if (!mn_is_finite(dt_s) || !mn_is_finite(vx_mps) || !mn_is_finite(vy_mps)) {
        return MN_ERR_NONFINITE;
    }
    if (!(dt_s > 0)) {
        return MN_ERR_RANGE;
    }
    const mn_grip_config_t *c = &g->cfg;
    /* the oldest velocity of the window against this one */
    const uint8_t p = g->hist_pos;
    if (g->hist_n == MN_GRIP_WINDOW) {
        g->a_meas_mps2 = (mn_fabs(vx_mps - g->vx_hist[p]) + mn_fabs(vy_mps - g->vy_hist[p])) /
                         ((mn_real_t)MN_GRIP_WINDOW * dt_s);
    } else {
        g->hist_n++;
    }
    g->vx_hist[p] = vx_mps;
    g->vy_hist[p] = vy_mps;
    g->hist_pos = (uint8_t)((p + 1u) % MN_GRIP_WINDOW);
    g->since_cut_s += dt_s;
    if (slip) {
        if (g->since_cut_s >= c->hold_s) {
            /* a new episode (or one that outlasted hold_s): the floor did not give what was asked */
            g->since_cut_s = 0;
            mn_real_t a = g->a_grip_mps2 * c->backoff;
            a = g->a_meas_mps2 > a ? g->a_meas_mps2 : a;
            a = a > g->a_grip_mps2 ? g->a_grip_mps2 : a;
            g->a_grip_mps2 = a < c->a_min_mps2 ? c->a_min_mps2 : a;
            if (g->episodes != 0xFFFFu) {
                g->episodes++;
            }
        }
        g->since_slip_s = 0;
    } else {
        g->since_slip_s += dt_s;
        if (g->since_slip_s >= c->hold_s) {
            mn_real_t a = g->a_grip_mps2 + c->recover_mps2_per_s * dt_s;
            g->a_grip_mps2 = a > c->a_max_mps2 ? c->a_max_mps2 : a;
        }
    }
    g->mu_est = g->a_grip_mps2 / MN_GRIP_STRAIGHT_PER_MU_MPS2;
    return MN_OK;
}
