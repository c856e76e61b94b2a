/* traction.c - slip-limited wheel loop and grip estimate (the laws are in mecanav/traction.h). */
#include "mecanav/traction.h"

#include "mn_math.h"

#define Q8 256
#define INT32_SAFE MN_R(1.0e9)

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
        !in_range(c->min_torque_duty, 0, MN_R(0.5)) || c->filter_log2 < 1 || c->filter_log2 > 7 ||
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
    const mn_real_t tf_s = (mn_real_t)(1u << c->filter_log2) * c->dt_s;
    /* alpha = (w - w_f) speed_lsb / T (rad/s^2 per speed LSB); to duty LSB through J / K_tau */
    const mn_real_t alpha_per_lsb = c->speed_lsb_radps / tf_s;
    const mn_real_t c_th = j_th / c->torque_per_duty_nm * alpha_per_lsb / c->duty_lsb;
    const mn_real_t c_w = c->wheel_inertia_kgm2 / c->torque_per_duty_nm * alpha_per_lsb / c->duty_lsb;
    const mn_real_t ke = c->emf_duty_per_radps * c->speed_lsb_radps / c->duty_lsb;
    const mn_real_t du_lim = c->current_limit_duty / c->duty_lsb;
    uint8_t ke_shift = 20;
    while (ke_shift > 0 && !(ke * (mn_real_t)((int32_t)1 << ke_shift) < MN_R(65535.0))) {
        ke_shift--;
    }
    if (!(ke * (mn_real_t)((int32_t)1 << ke_shift) < MN_R(65535.0)) || ke_shift < 8 || !(c_th * Q8 < MN_R(1.0e6)) || !(du_lim * Q8 < INT32_SAFE) ||
        !(c_th * Q8 >= 1)) {
        return MN_ERR_RANGE; /* units the integer step cannot carry */
    }
    mn_trc_t n;
    n.ke_q = (int32_t)(ke * (mn_real_t)((int32_t)1 << ke_shift) + MN_R(0.5));
    n.ke_shift = ke_shift;
    n.c_th_q8 = (int32_t)(c_th * Q8 + MN_R(0.5));
    n.c_w_q8 = (int32_t)(c_w * Q8 + MN_R(0.5));
    n.c_th_b_q8 = (int32_t)(c_th / c->brake_torque_ratio * Q8 + MN_R(0.5));
    n.c_w_b_q8 = (int32_t)(c_w / c->brake_torque_ratio * Q8 + MN_R(0.5));
    n.c_g_q8 = (int32_t)(c->grip_use * Q8 + MN_R(0.5));
    n.dw_max_q8 = (int32_t)(MN_R(2.0e9) / (mn_real_t)n.c_th_q8);
    n.du_lim_q8 = (int32_t)(du_lim * Q8 + MN_R(0.5));
    n.du_min_q8 = (int32_t)(c->min_torque_duty / c->duty_lsb * Q8 + MN_R(0.5));
    n.fric_q8 = (int32_t)(c->friction_duty / c->duty_lsb * Q8 + MN_R(0.5));
    n.release_q8 = (int32_t)(c->release_per_s * c->dt_s / c->duty_lsb * Q8 + MN_R(0.5));
    if (n.release_q8 < 1) {
        n.release_q8 = 1;
    }
    n.k = c->filter_log2;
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
    t->u_prev = duty_lsb;
    t->w_f_q8 = t->w_f2_q8 = 0;
    t->du_f1_q8 = t->du_f_q8 = 0;
    t->cap_pos_q8 = t->du_lim_q8;
    t->cap_neg_q8 = t->du_lim_q8;
    t->slip = 0;
    return MN_OK;
}

/* x * y / 2^s for |x * y| < 2^31 (checked at init), rounding towards minus infinity */
static int32_t mul_q8(int32_t x, int32_t y) { return (x * y) >> 8; }

int16_t mn_trc_step(mn_trc_t *t, int16_t duty_request_lsb, int16_t speed_lsb)
{
    /* back-EMF duty: ke_q < 65535 (init), so the product with an int16 fits */
    const int32_t emf = (t->ke_q * speed_lsb) >> t->ke_shift;
    int32_t du = (int32_t)t->u_prev - emf;
    const int32_t w_q8 = (int32_t)speed_lsb * Q8;
    int32_t du_q8 = du * Q8;
    du_q8 = du_q8 > t->du_lim_q8 ? t->du_lim_q8 : (du_q8 < -t->du_lim_q8 ? -t->du_lim_q8 : du_q8);
    du_q8 -= speed_lsb > 0 ? t->fric_q8 : (speed_lsb < 0 ? -t->fric_q8 : 0); /* friction opposes the motion */
    if (!t->primed) {
        t->w_f_q8 = t->w_f2_q8 = w_q8;
        t->du_f1_q8 = t->du_f_q8 = du_q8;
        t->primed = true;
    }
    /* two cascaded low-passes L = 1 / (1 + s T): w1 - w2 = T L^2(dw/dt), compared with L^2(du) */
    t->w_f_q8 += (w_q8 - t->w_f_q8) >> t->k;
    t->w_f2_q8 += (t->w_f_q8 - t->w_f2_q8) >> t->k;
    t->du_f1_q8 += (du_q8 - t->du_f1_q8) >> t->k;
    t->du_f_q8 += (t->du_f1_q8 - t->du_f_q8) >> t->k;
    int32_t dw = t->w_f_q8 - t->w_f2_q8;
    dw = dw > t->dw_max_q8 ? t->dw_max_q8 : (dw < -t->dw_max_q8 ? -t->dw_max_q8 : dw);
    const int32_t f = t->du_f_q8;
    /* braking (torque against the motion) moves the wheel harder per duty: the gear's loss helps */
    const bool braking = (f < 0) == (speed_lsb > 0) && speed_lsb != 0;
    const int32_t c_th = braking ? t->c_th_b_q8 : t->c_th_q8;
    const int32_t a_th = mul_q8(c_th, dw); /* (J_th / K_tau) alpha, duty LSB Q8 */
    uint8_t slip = 0;
    if (f > t->du_min_q8 && a_th > f) {
        slip = MN_TRC_SLIP_POS;
    } else if (f < -t->du_min_q8 && a_th < f) {
        slip = MN_TRC_SLIP_NEG;
    }
    if (slip) {
        /* the floor's torque while slipping, and the cap that moves the wheel with the chassis */
        const int32_t ground = f - mul_q8(braking ? t->c_w_b_q8 : t->c_w_q8, dw);
        int32_t cap = mul_q8(t->c_g_q8, ground < 0 ? -ground : ground);
        cap = cap < t->du_min_q8 ? t->du_min_q8 : cap;
        if (slip == MN_TRC_SLIP_POS) {
            t->cap_pos_q8 = cap < t->cap_pos_q8 ? cap : t->cap_pos_q8;
        } else {
            t->cap_neg_q8 = cap < t->cap_neg_q8 ? cap : t->cap_neg_q8;
        }
        const bool along = (slip == MN_TRC_SLIP_POS) == (speed_lsb >= 0);
        slip |= along ? MN_TRC_SLIP_DRIVE : MN_TRC_SLIP_BRAKE;
        if (t->slip_ticks != 0xFFFFu) {
            t->slip_ticks++;
        }
    }
    if (!(slip & MN_TRC_SLIP_POS)) {
        const int32_t c = t->cap_pos_q8 + t->release_q8;
        t->cap_pos_q8 = c > t->du_lim_q8 ? t->du_lim_q8 : c;
    }
    if (!(slip & MN_TRC_SLIP_NEG)) {
        const int32_t c = t->cap_neg_q8 + t->release_q8;
        t->cap_neg_q8 = c > t->du_lim_q8 ? t->du_lim_q8 : c;
    }
    t->slip = slip;
    t->latched |= slip;
    /* the request within back-EMF -cap(-) .. +cap(+) */
    const int32_t hi = emf + (t->cap_pos_q8 >> 8);
    const int32_t lo = emf - (t->cap_neg_q8 >> 8);
    int32_t u = duty_request_lsb;
    u = u > hi ? hi : (u < lo ? lo : u);
    t->u_prev = (int16_t)u;
    return (int16_t)u;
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
