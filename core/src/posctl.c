/* posctl.c - field-frame position controller (the law is documented in mecanav/posctl.h). */
#include "mecanav/posctl.h"

#include "mn_bits.h"
#include "mn_math.h"

#define SEG_MIN_LEN_M MN_R(1e-6)
#define RADPS_TO_RPM (MN_R(30.0) / MN_PI)

static int pose_finite(const mn_pose2d_t *p)
{
    return mn_is_finite(p->x_m) && mn_is_finite(p->y_m) && mn_is_finite(p->theta_rad);
}

mn_status_t mn_posctl_check_config(const mn_posctl_config_t *cfg)
{
    if (cfg == NULL) {
        return MN_ERR_NULL;
    }
    const mn_real_t pos[] = {cfg->vmax_mps, cfg->amax_mps2, cfg->omega_max_radps, cfg->alpha_max_radps2,
                             cfg->k_pos_per_s, cfg->k_cross_per_s, cfg->k_heading_per_s, cfg->pos_tol_m,
                             cfg->heading_tol_rad, cfg->wheel_max_radps};
    if (!mn_is_finite(cfg->corner_max_rad)) {
        return MN_ERR_NONFINITE;
    }
    for (size_t k = 0; k < sizeof pos / sizeof pos[0]; ++k) {
        if (!mn_is_finite(pos[k])) {
            return MN_ERR_NONFINITE;
        }
    }
    for (size_t k = 0; k < sizeof pos / sizeof pos[0]; ++k) {
        if (!(pos[k] > 0)) {
            return MN_ERR_RANGE;
        }
    }
    if (!(cfg->corner_max_rad >= 0 && cfg->corner_max_rad <= MN_PI)) {
        return MN_ERR_RANGE;
    }
    return MN_OK;
}

/* Wrap to [-pi, pi): two comparisons for the usual case (|a| < 3 pi), fmod otherwise. */
static mn_real_t wrap_fast(mn_real_t a)
{
    if (a >= MN_PI) {
        a -= 2 * MN_PI;
    } else if (a < -MN_PI) {
        a += 2 * MN_PI;
    } else {
        return a;
    }
    if (a >= MN_PI || a < -MN_PI) {
        a = mn_wrap_angle(a);
    }
    return a;
}

/* Where min(vmax, P) reaches vmax: on the linear piece (vmax / k) when vmax <= a / k, else on the
 * square-root piece, (vmax^2 + (a / k)^2) / (2 a). */
static mn_real_t cruise_from(mn_real_t vmax, mn_real_t a, mn_real_t k)
{
    const mn_real_t va = a / k;
    return vmax <= va ? vmax / k : (vmax * vmax + va * va) / (2 * a);
}

static void derive_cfg(mn_posctl_t *pc)
{
    const mn_posctl_config_t *c = &pc->cfg;
    pc->cos_corner = mn_cos(c->corner_max_rad);
    pc->pos_tol2 = c->pos_tol_m * c->pos_tol_m;
    pc->vmax2 = c->vmax_mps * c->vmax_mps;
    pc->two_amax = 2 * c->amax_mps2;
    pc->two_alpha = 2 * c->alpha_max_radps2;
    pc->omega_max2 = c->omega_max_radps * c->omega_max_radps;
    const mn_real_t va = c->amax_mps2 / c->k_pos_per_s; /* speed where the profile's pieces meet */
    pc->lin_d_m = va / c->k_pos_per_s;
    pc->sq_off_m2ps2 = va * va;
    const mn_real_t wa = c->alpha_max_radps2 / c->k_heading_per_s;
    pc->lin_e_rad = wa / c->k_heading_per_s;
    pc->sq_off_rad2ps2 = wa * wa;
    pc->cruise_d_m = cruise_from(c->vmax_mps, c->amax_mps2, c->k_pos_per_s);
    pc->cruise_e_rad = cruise_from(c->omega_max_radps, c->alpha_max_radps2, c->k_heading_per_s);
    pc->dt_cached_s = 0;
}

/* Stop points and the path length from each waypoint to the next stop point. */
static void derive_stops(mn_posctl_t *pc)
{
    uint16_t mask = 0;
    const uint8_t n = pc->count;
    for (uint8_t i = 0; i < n; ++i) {
        int stop = (i + 1 == n) || pc->seg_len_m[i] == 0 || pc->seg_len_m[i + 1] == 0;
        if (!stop) {
            mn_real_t c = pc->seg_ux[i] * pc->seg_ux[i + 1] + pc->seg_uy[i] * pc->seg_uy[i + 1];
            stop = c < pc->cos_corner;
        }
        if (stop) {
            mask |= (uint16_t)(1u << i);
        }
    }
    pc->stop_mask = mask;
    for (int i = (int)n - 1; i >= 0; --i) {
        if ((mask >> i) & 1u) {
            pc->to_stop_m[i] = 0;
        } else {
            pc->to_stop_m[i] = pc->seg_len_m[i + 1] + pc->to_stop_m[i + 1];
        }
    }
}

mn_status_t mn_posctl_init(mn_posctl_t *pc, const mn_posctl_config_t *cfg, const mn_kinematics_t *kin)
{
    if (pc == NULL || kin == NULL) {
        return MN_ERR_NULL;
    }
    mn_status_t st = mn_posctl_check_config(cfg);
    if (st != MN_OK) {
        return st;
    }
    pc->cfg = *cfg;
    derive_cfg(pc);
    pc->dv_max = pc->dv_max2 = pc->dw_max = 0;
    pc->kin = kin;
    pc->start.x_m = pc->start.y_m = pc->start.theta_rad = 0;
    for (int i = 0; i < MN_POSCTL_MAX_WAYPOINTS; ++i) {
        pc->wp[i] = pc->start;
        pc->seg_ux[i] = 1;
        pc->seg_uy[i] = 0;
        pc->seg_len_m[i] = 0;
        pc->to_stop_m[i] = 0;
    }
    pc->stop_mask = 0;
    pc->count = 0;
    pc->index = 0;
    pc->mode = MN_POSCTL_IDLE;
    pc->vfx_mps = pc->vfy_mps = pc->omega_radps = 0;
    pc->grip_on = false;
    pc->a_grip_mps2 = cfg->amax_mps2;
    pc->brake_share = 1;
    return MN_OK;
}

mn_status_t mn_posctl_set_grip(mn_posctl_t *pc, bool on, mn_real_t a_grip_mps2, mn_real_t brake_share)
{
    if (pc == NULL) {
        return MN_ERR_NULL;
    }
    if (!mn_is_finite(a_grip_mps2) || !mn_is_finite(brake_share)) {
        return MN_ERR_NONFINITE;
    }
    if (on && (!(a_grip_mps2 > 0) || !(brake_share > 0) || brake_share > 1)) {
        return MN_ERR_RANGE;
    }
    pc->grip_on = on;
    pc->a_grip_mps2 = a_grip_mps2;
    pc->brake_share = brake_share;
    return MN_OK;
}

mn_status_t mn_posctl_rewind(mn_posctl_t *pc, mn_real_t vfx_mps, mn_real_t vfy_mps)
{
    if (pc == NULL) {
        return MN_ERR_NULL;
    }
    if (!mn_is_finite(vfx_mps) || !mn_is_finite(vfy_mps)) {
        return MN_ERR_NONFINITE;
    }
    const mn_real_t v2 = pc->vfx_mps * pc->vfx_mps + pc->vfy_mps * pc->vfy_mps;
    if (v2 > 0) {
        const mn_real_t along = (vfx_mps * pc->vfx_mps + vfy_mps * pc->vfy_mps) / v2; /* share of |v| */
        if (along < 1) {
            const mn_real_t k = along > 0 ? along : 0;
            pc->vfx_mps *= k;
            pc->vfy_mps *= k;
        }
    }
    return MN_OK;
}

/* The mecanum bound's direction factor 1 / (|cos phi| + |sin phi|) of a robot-frame vector
 * (x, y) (docs/derivations/traction.md); 1 for the zero vector. */
static mn_real_t grip_geom(mn_real_t x, mn_real_t y)
{
    const mn_real_t l1 = mn_fabs(x) + mn_fabs(y);
    return l1 > 0 ? mn_sqrt(x * x + y * y) / l1 : MN_R(1.0);
}

mn_status_t mn_posctl_set_config(mn_posctl_t *pc, const mn_posctl_config_t *cfg)
{
    if (pc == NULL) {
        return MN_ERR_NULL;
    }
    mn_status_t st = mn_posctl_check_config(cfg);
    if (st != MN_OK) {
        return st;
    }
    pc->cfg = *cfg;
    derive_cfg(pc);
    derive_stops(pc);
    return MN_OK;
}

mn_status_t mn_posctl_check_path(const mn_pose2d_t *current, const mn_pose2d_t *waypoints, uint8_t count)
{
    if (current == NULL || waypoints == NULL) {
        return MN_ERR_NULL;
    }
    if (count == 0 || count > MN_POSCTL_MAX_WAYPOINTS) {
        return MN_ERR_RANGE;
    }
    if (!pose_finite(current)) {
        return MN_ERR_NONFINITE;
    }
    for (uint8_t i = 0; i < count; ++i) {
        if (!pose_finite(&waypoints[i])) {
            return MN_ERR_NONFINITE;
        }
    }
    return MN_OK;
}

mn_status_t mn_posctl_set_path(mn_posctl_t *pc, const mn_pose2d_t *current, const mn_pose2d_t *waypoints,
                               uint8_t count)
{
    if (pc == NULL) {
        return MN_ERR_NULL;
    }
    const mn_status_t chk = mn_posctl_check_path(current, waypoints, count);
    if (chk != MN_OK) {
        return chk;
    }
    pc->start = *current;
    pc->start.theta_rad = mn_wrap_angle(current->theta_rad);
    for (uint8_t i = 0; i < count; ++i) {
        const mn_pose2d_t *a = (i == 0) ? &pc->start : &pc->wp[i - 1];
        pc->wp[i] = waypoints[i];
        pc->wp[i].theta_rad = mn_wrap_angle(waypoints[i].theta_rad);
        mn_real_t dx = pc->wp[i].x_m - a->x_m;
        mn_real_t dy = pc->wp[i].y_m - a->y_m;
        mn_real_t len = mn_sqrt(dx * dx + dy * dy);
        if (len < SEG_MIN_LEN_M || !mn_is_finite(len)) {
            pc->seg_len_m[i] = 0;
            pc->seg_ux[i] = 1;
            pc->seg_uy[i] = 0;
        } else {
            pc->seg_len_m[i] = len;
            pc->seg_ux[i] = dx / len;
            pc->seg_uy[i] = dy / len;
        }
    }
    pc->count = count;
    pc->index = 0;
    pc->mode = MN_POSCTL_RUNNING;
    derive_stops(pc);
    return MN_OK;
}

mn_status_t mn_posctl_set_goal(mn_posctl_t *pc, const mn_pose2d_t *current, const mn_pose2d_t *goal)
{
    return mn_posctl_set_path(pc, current, goal, 1);
}

mn_status_t mn_posctl_stop(mn_posctl_t *pc)
{
    if (pc == NULL) {
        return MN_ERR_NULL;
    }
    pc->mode = MN_POSCTL_IDLE;
    pc->vfx_mps = pc->vfy_mps = pc->omega_radps = 0;
    return MN_OK;
}

/* sign(d) min(vmax, P(|d|)) with P = k |d| up to lin = a / k^2, sqrt(2 a |d| - (a / k)^2) beyond
 * (mecanav/posctl.h); the square root only on the braking ramp below vmax. */
static mn_real_t profile_speed(mn_real_t d, mn_real_t vmax, mn_real_t vmax2, mn_real_t two_a, mn_real_t k,
                               mn_real_t lin, mn_real_t sq_off, mn_real_t cruise)
{
    const mn_real_t ad = mn_fabs(d);
    mn_real_t v;
    if (ad >= cruise) {
        v = vmax; /* P(ad) >= vmax: one comparison while cruising */
    } else if (ad <= lin) {
        v = k * ad;
        if (v > vmax) {
            v = vmax;
        }
    } else {
        const mn_real_t v2 = two_a * ad - sq_off;
        v = v2 >= vmax2 ? vmax : mn_sqrt(v2);
    }
    return d < 0 ? -v : v;
}

typedef struct {
    mn_real_t s, c, d, e;
} seg_err_t;

static void segment_errors(const mn_posctl_t *pc, uint8_t i, const mn_pose2d_t *p, seg_err_t *se)
{
    const mn_pose2d_t *a = (i == 0) ? &pc->start : &pc->wp[i - 1];
    const mn_real_t ux = pc->seg_ux[i], uy = pc->seg_uy[i];
    const mn_real_t rx = p->x_m - a->x_m, ry = p->y_m - a->y_m;
    se->s = rx * ux + ry * uy;
    se->c = ry * ux - rx * uy;
    se->d = (pc->seg_len_m[i] - se->s) + pc->to_stop_m[i];
    se->e = wrap_fast(pc->wp[i].theta_rad - p->theta_rad);
}

/* The step; cs = {cos, sin} of pose->theta_rad from the caller, or NULL to compute them here. */
static mn_status_t step(mn_posctl_t *pc, const mn_pose2d_t *pose, const mn_real_t *cs, mn_real_t dt_s,
                        mn_posctl_output_t *out)
{
    if (pc == NULL || pose == NULL || out == NULL) {
        return MN_ERR_NULL;
    }
    if (!pose_finite(pose) || !mn_is_finite(dt_s)) {
        return MN_ERR_NONFINITE;
    }
    if (!(dt_s > 0)) {
        return MN_ERR_RANGE;
    }
    if (cs != NULL) {
        if (!mn_is_finite(cs[0]) || !mn_is_finite(cs[1])) {
            return MN_ERR_NONFINITE;
        }
        const mn_real_t n2 = cs[0] * cs[0] + cs[1] * cs[1];
        if (!(n2 >= MN_R(0.98) && n2 <= MN_R(1.02))) {
            return MN_ERR_RANGE; /* not a (cos, sin) pair */
        }
    }
    if (pc->mode == MN_POSCTL_IDLE) {
        mn_posctl_output_t o;
        o.along_m = o.cross_m = o.dist_to_stop_m = o.heading_err_rad = 0;
        o.desaturated = false;
        o.chassis.vx_mps = o.chassis.vy_mps = o.chassis.omega_radps = 0;
        for (int w = 0; w < MN_WHEEL_COUNT; ++w) {
            o.wheels.w_radps[w] = 0;
            o.wheel_rpm[w] = 0;
        }
        o.target_index = pc->index;
        o.mode = MN_POSCTL_IDLE;
        o.arrived = false;
        *out = o;
        return MN_OK;
    }

    /* Nothing is stored unless the whole step succeeds: work on locals. */
    const mn_posctl_config_t *cfg = &pc->cfg;
    uint8_t idx = pc->index;
    uint8_t mode = pc->mode;
    seg_err_t se;
    for (;;) {
        segment_errors(pc, idx, pose, &se);
        if (mode != MN_POSCTL_RUNNING) {
            break;
        }
        if ((pc->stop_mask >> idx) & 1u) {
            /* at a stop point d = |AB| - s, so |B - p|^2 = d^2 + c^2 */
            /* |d| <= tol first: the squares only near the stop point */
            const int reached = mn_fabs(se.d) <= cfg->pos_tol_m && se.d * se.d + se.c * se.c <= pc->pos_tol2 &&
                                mn_fabs(se.e) <= cfg->heading_tol_rad;
            if (!reached) {
                break;
            }
            if (idx + 1 == pc->count) {
                mode = MN_POSCTL_ARRIVED; /* latched; keep holding this pose */
                break;
            }
            idx++;
        } else if (se.s >= pc->seg_len_m[idx]) {
            idx++; /* pass-through waypoint (never the last one: that is a stop point) */
        } else {
            break;
        }
    }

    /* Targets in the field frame. */
    const mn_real_t ux = pc->seg_ux[idx], uy = pc->seg_uy[idx];
    if (mn_bits(dt_s) != mn_bits(pc->dt_cached_s)) {
        pc->dv_max = cfg->amax_mps2 * dt_s; /* derived values only: the state proper is untouched */
        pc->dv_max2 = pc->dv_max * pc->dv_max;
        pc->dw_max = cfg->alpha_max_radps2 * dt_s;
        pc->dt_cached_s = dt_s;
    }
    const mn_real_t ct = cs != NULL ? cs[0] : mn_cos(pose->theta_rad);
    const mn_real_t st = cs != NULL ? cs[1] : mn_sin(pose->theta_rad);
    mn_real_t two_a = pc->two_amax, lin_d = pc->lin_d_m, sq_off = pc->sq_off_m2ps2, cruise = pc->cruise_d_m;
    if (pc->grip_on) {
        /* braking along the segment at what the floor gives in its robot-frame direction */
        mn_real_t a = pc->brake_share * pc->a_grip_mps2 * grip_geom(ct * ux + st * uy, -st * ux + ct * uy);
        if (a < cfg->amax_mps2) {
            const mn_real_t va = a / cfg->k_pos_per_s;
            two_a = 2 * a;
            lin_d = va / cfg->k_pos_per_s;
            sq_off = va * va;
            cruise = cruise_from(cfg->vmax_mps, a, cfg->k_pos_per_s);
        }
    }
    const mn_real_t vt = profile_speed(se.d, cfg->vmax_mps, pc->vmax2, two_a, cfg->k_pos_per_s, lin_d, sq_off, cruise);
    const mn_real_t vn = -cfg->k_cross_per_s * se.c;
    mn_real_t tvx = vt * ux - vn * uy;
    mn_real_t tvy = vt * uy + vn * ux;
    /* |v| <= |vx| + |vy|: the squares only when the cheap bound does not settle it */
    if (mn_fabs(tvx) + mn_fabs(tvy) > cfg->vmax_mps) {
        const mn_real_t v2 = tvx * tvx + tvy * tvy;
        if (v2 > pc->vmax2) {
            const mn_real_t k = cfg->vmax_mps / mn_sqrt(v2);
            tvx *= k;
            tvy *= k;
        }
    }
    /* Acceleration limit on the change of the command, |dv| <= amax dt (a vector limit), with
     * priority to the cross-track component: the along-track change gets what is left. */
    mn_real_t dvx = tvx - pc->vfx_mps, dvy = tvy - pc->vfy_mps;
    mn_real_t dv_max = pc->dv_max;
    mn_real_t dv_max2 = pc->dv_max2;
    if (pc->grip_on) {
        const mn_real_t a = pc->a_grip_mps2 * grip_geom(ct * dvx + st * dvy, -st * dvx + ct * dvy);
        if (a < cfg->amax_mps2) {
            dv_max = a * dt_s;
            dv_max2 = dv_max * dv_max;
        }
    }
    if (mn_fabs(dvx) + mn_fabs(dvy) > dv_max && dvx * dvx + dvy * dvy > dv_max2) {
        mn_real_t dn = dvy * ux - dvx * uy; /* components along n and t */
        mn_real_t dtl = dvx * ux + dvy * uy;
        if (dn > dv_max) {
            dn = dv_max;
            dtl = 0;
        } else if (dn < -dv_max) {
            dn = -dv_max;
            dtl = 0;
        } else {
            const mn_real_t budget = mn_sqrt(dv_max2 - dn * dn);
            if (dtl > budget) {
                dtl = budget;
            } else if (dtl < -budget) {
                dtl = -budget;
            }
        }
        dvx = dtl * ux - dn * uy;
        dvy = dtl * uy + dn * ux;
    }
    mn_real_t vfx = pc->vfx_mps + dvx, vfy = pc->vfy_mps + dvy;

    const mn_real_t tw = profile_speed(se.e, cfg->omega_max_radps, pc->omega_max2,
                                       pc->two_alpha, cfg->k_heading_per_s, pc->lin_e_rad, pc->sq_off_rad2ps2,
                                       pc->cruise_e_rad);
    mn_real_t dw = tw - pc->omega_radps;
    const mn_real_t dw_max = pc->dw_max;
    if (dw > dw_max) {
        dw = dw_max;
    } else if (dw < -dw_max) {
        dw = -dw_max;
    }
    mn_real_t w = pc->omega_radps + dw;

    /* Field -> robot frame, wheels, desaturation. */
    mn_chassis_speeds_t ch;
    ch.vx_mps = ct * vfx + st * vfy;
    ch.vy_mps = -st * vfx + ct * vfy;
    ch.omega_radps = w;
    mn_wheel_speeds_t wh;
    mn_status_t s = mn_kin_inverse(pc->kin, &ch, &wh);
    if (s != MN_OK) {
        return s;
    }
    mn_real_t peak_in = 0;
    uint8_t peak_i = 0;
    for (uint8_t i = 0; i < MN_WHEEL_COUNT; ++i) {
        const mn_real_t a = mn_fabs(wh.w_radps[i]);
        if (a > peak_in) {
            peak_in = a;
            peak_i = i;
        }
    }
    bool desat = false;
    if (peak_in > cfg->wheel_max_radps) {
        /* Too fast for a wheel: mn_kin_desaturate scales all four by one factor (called only
         * then: it costs ~900 cycles on the AVR); scale the stored command alike. */
        s = mn_kin_desaturate(&wh, cfg->wheel_max_radps, &wh);
        if (s != MN_OK) {
            return s;
        }
        const mn_real_t k = mn_fabs(wh.w_radps[peak_i]) / peak_in;
        vfx *= k;
        vfy *= k;
        w *= k;
        ch.vx_mps *= k;
        ch.vy_mps *= k;
        ch.omega_radps = w;
        desat = true;
    }
    mn_real_t rpm[MN_WHEEL_COUNT];
    for (int i = 0; i < MN_WHEEL_COUNT; ++i) {
        rpm[i] = wh.w_radps[i] * RADPS_TO_RPM;
        if (!mn_is_finite(rpm[i])) {
            return MN_ERR_RANGE;
        }
    }
    /* Success from here on: store the state and write *out field by field (no local copy). */
    pc->vfx_mps = vfx;
    pc->vfy_mps = vfy;
    pc->omega_radps = w;
    pc->index = idx;
    pc->mode = mode;

    out->chassis = ch;
    out->wheels = wh;
    for (int i = 0; i < MN_WHEEL_COUNT; ++i) {
        out->wheel_rpm[i] = rpm[i];
    }
    out->along_m = se.s;
    out->cross_m = se.c;
    out->dist_to_stop_m = se.d;
    out->heading_err_rad = se.e;
    out->target_index = idx;
    out->mode = mode;
    out->arrived = (mode == MN_POSCTL_ARRIVED);
    out->desaturated = desat;
    return MN_OK;
}

mn_status_t mn_posctl_step(mn_posctl_t *pc, const mn_pose2d_t *pose, mn_real_t dt_s, mn_posctl_output_t *out)
{
    return step(pc, pose, NULL, dt_s, out);
}

mn_status_t mn_posctl_step_cs(mn_posctl_t *pc, const mn_pose2d_t *pose, mn_real_t cos_theta, mn_real_t sin_theta,
                              mn_real_t dt_s, mn_posctl_output_t *out)
{
    const mn_real_t cs[2] = {cos_theta, sin_theta};
    return step(pc, pose, cs, dt_s, out);
}
