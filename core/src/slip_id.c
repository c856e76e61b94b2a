/*
 * slip_id.c - wheel-naming slip identifier (see mecanav/slip_id.h and docs/derivations/slip.md).
 */
#include "mecanav/slip_id.h"

#include "mn_math.h"
#include "odom_common.h"

/* Wheel speed of the reference robot at duty 1, no load: 7580 rpm motor / 15:1 gearhead. */
#define MN_SLIP_FREE_SPEED_DEFAULT MN_R(52.9)

/* A tracking-cue decision is clear (refreshes the history) when the other candidate's squared
 * tracking error exceeds the best one's by this fraction of the slip squared. */
#define MN_SLIP_TRACKING_MARGIN MN_R(0.25)

bool mn__all_finite(const mn_real_t *v, int n)
{
    for (int i = 0; i < n; i++) {
        if (!mn_is_finite(v[i])) {
            return false;
        }
    }
    return true;
}

void mn__consistency(const mn_kinematics_t *kin, const mn_real_t w[MN_WHEEL_COUNT], mn_real_t gyro_radps,
                     bool gyro_valid, mn_real_t *residual, mn_real_t omega[MN_WHEEL_COUNT],
                     mn_real_t mismatch[MN_WHEEL_COUNT])
{
    mn_real_t r = 0;
    for (int i = 0; i < MN_WHEEL_COUNT; i++) {
        r += kin->null_vec[i] * w[i];
    }
    *residual = r;
    for (int k = 0; k < MN_WHEEL_COUNT; k++) {
        mn_real_t s = 0;
        if (kin->triplet_mask & (1u << k)) {
            const mn_real_t *row = kin->triplet[k][2];
            for (int i = 0; i < MN_WHEEL_COUNT; i++) {
                if (row[i] != 0) { /* a zero costs a compare, not a multiply (AVR soft float) */
                    s += row[i] * w[i];
                }
            }
        }
        omega[k] = s;
        mismatch[k] = gyro_valid ? s - gyro_radps : 0;
    }
}

void mn__translation(const mn_real_t m[3][MN_WHEEL_COUNT], const mn_real_t w[MN_WHEEL_COUNT], mn_chassis_speeds_t *out)
{
    mn_real_t vx = 0, vy = 0;
    for (int i = 0; i < MN_WHEEL_COUNT; i++) {
        if (m[0][i] != 0) {
            vx += m[0][i] * w[i];
        }
        if (m[1][i] != 0) {
            vy += m[1][i] * w[i];
        }
    }
    out->vx_mps = vx;
    out->vy_mps = vy;
}

mn_status_t mn_slip_config_default(mn_slip_config_t *cfg)
{
    if (cfg == NULL) {
        return MN_ERR_NULL;
    }
    cfg->residual_threshold_radps = MN_R(0.5);
    cfg->gyro_tolerance_radps = MN_R(0.05);
    cfg->wheel_free_speed_radps = MN_SLIP_FREE_SPEED_DEFAULT;
    cfg->torque_deadband = MN_R(0.02);
    cfg->hold_updates = 5;
    return MN_OK;
}

static mn_status_t check_config(const mn_slip_config_t *cfg)
{
    if (!mn_is_finite(cfg->residual_threshold_radps) || !mn_is_finite(cfg->gyro_tolerance_radps) ||
        !mn_is_finite(cfg->wheel_free_speed_radps) || !mn_is_finite(cfg->torque_deadband)) {
        return MN_ERR_NONFINITE;
    }
    if (!(cfg->residual_threshold_radps > 0) || !(cfg->gyro_tolerance_radps > 0) ||
        !(cfg->wheel_free_speed_radps >= 0) || !(cfg->torque_deadband >= 0)) {
        return MN_ERR_RANGE;
    }
    return MN_OK;
}

mn_status_t mn_slip_id_init(mn_slip_id_t *sid, const mn_kinematics_t *kin, const mn_slip_config_t *cfg)
{
    if (sid == NULL || kin == NULL || cfg == NULL) {
        return MN_ERR_NULL;
    }
    mn_status_t st = check_config(cfg);
    if (st != MN_OK) {
        return st;
    }
    mn_slip_id_t s;
    s.cfg = *cfg;
    for (int i = 0; i < MN_WHEEL_COUNT; i++) {
        mn_real_t n = kin->null_vec[i];
        /* |n_i| tiny: a slip of wheel i hardly shows in the residual; do not name it. */
        s.inv_null[i] = (mn_fabs(n) > MN_R(1e-3)) ? MN_R(1.0) / n : 0;
    }
    s.inv_free_speed = cfg->wheel_free_speed_radps > 0 ? MN_R(1.0) / cfg->wheel_free_speed_radps : 0;
    s.last_wheel = -1;
    s.hold_left = 0;
    s.initialised = true;
    *sid = s;
    return MN_OK;
}

mn_status_t mn_slip_id_reset(mn_slip_id_t *sid)
{
    if (sid == NULL) {
        return MN_ERR_NULL;
    }
    if (!sid->initialised) {
        return MN_ERR_STATE;
    }
    sid->last_wheel = -1;
    sid->hold_left = 0;
    return MN_OK;
}

static mn_status_t check_obs(const mn_slip_obs_t *obs)
{
    if (!mn__all_finite(obs->wheel_radps, MN_WHEEL_COUNT)) {
        return MN_ERR_NONFINITE;
    }
    if (obs->gyro_valid && !mn_is_finite(obs->gyro_rate_radps)) {
        return MN_ERR_NONFINITE;
    }
    if (obs->setpoint_valid && !mn__all_finite(obs->setpoint_radps, MN_WHEEL_COUNT)) {
        return MN_ERR_NONFINITE;
    }
    if (obs->motor_cmd_valid) {
        if (!mn__all_finite(obs->motor_cmd, MN_WHEEL_COUNT)) {
            return MN_ERR_NONFINITE;
        }
        for (int i = 0; i < MN_WHEEL_COUNT; i++) {
            if (!(mn_fabs(obs->motor_cmd[i]) <= MN_R(1.0))) {
                return MN_ERR_RANGE;
            }
        }
    }
    return MN_OK;
}

/* Sign of the drive torque of wheel i: +1, -1, or 0 when unknown / inside the deadband. */
static int torque_sign(const mn_slip_id_t *sid, const mn_slip_obs_t *obs, int i)
{
    if (!obs->motor_cmd_valid) {
        return 0;
    }
    /* DC motor: current ~ (V duty - ke w) / R, i.e. proportional to duty - w / w_free. */
    mn_real_t t = obs->motor_cmd[i] - obs->wheel_radps[i] * sid->inv_free_speed;
    if (t > sid->cfg.torque_deadband) {
        return 1;
    }
    if (t < -sid->cfg.torque_deadband) {
        return -1;
    }
    return 0;
}

mn_status_t mn_slip_id_update(mn_slip_id_t *sid, const mn_kinematics_t *kin, const mn_slip_obs_t *obs,
                              mn_slip_verdict_t *out)
{
    if (sid == NULL || kin == NULL || obs == NULL || out == NULL) {
        return MN_ERR_NULL;
    }
    if (!sid->initialised) {
        return MN_ERR_STATE;
    }
    mn_status_t st = check_obs(obs);
    if (st != MN_OK) {
        return st;
    }
    const mn_real_t *w = obs->wheel_radps;
    mn_slip_verdict_t v;
    mn__consistency(kin, w, obs->gyro_rate_radps, obs->gyro_valid, &v.residual_radps, v.triplet_omega_radps,
                    v.gyro_mismatch_radps);
    v.candidate_mask = 0;
    v.slip_mask = 0;
    v.slip_wheel = -1;
    v.evidence = MN_SLIP_EV_NONE;
    v.slip_radps = 0;

    int named = -1, strong = 0;
    if (mn_fabs(v.residual_radps) > sid->cfg.residual_threshold_radps) {
        /* Candidates: wheels the residual can see whose triplet matches the gyro best. */
        mn_real_t best = 0;
        int have_best = 0;
        for (int k = 0; k < MN_WHEEL_COUNT; k++) {
            if (sid->inv_null[k] != 0 && (kin->triplet_mask & (1u << k))) {
                mn_real_t m = mn_fabs(v.gyro_mismatch_radps[k]);
                if (!have_best || m < best) {
                    best = m;
                    have_best = 1;
                }
            }
        }
        int ncand = 0;
        for (int k = 0; k < MN_WHEEL_COUNT && have_best; k++) {
            if (sid->inv_null[k] != 0 && (kin->triplet_mask & (1u << k)) &&
                (!obs->gyro_valid || mn_fabs(v.gyro_mismatch_radps[k]) <= best + sid->cfg.gyro_tolerance_radps)) {
                v.candidate_mask = (uint8_t)(v.candidate_mask | (1u << k));
                named = k;
                ncand++;
            }
        }
        if (ncand == 1 && obs->gyro_valid) {
            v.evidence = MN_SLIP_EV_GYRO;
            strong = 1;
        } else if (ncand > 1) {
            named = -1;
            /* Cue 1: torque direction. Under hypothesis c the slip of wheel c is residual / n_c;
             * it must have the sign of wheel c's torque. Agreement +1, unknown 0, contradiction -1;
             * a unique best agreement names the wheel. */
            int best_agree = -2, n_best = 0, torque_pick = -1;
            for (int c = 0; c < MN_WHEEL_COUNT; c++) {
                if (v.candidate_mask & (1u << c)) {
                    mn_real_t s = v.residual_radps * sid->inv_null[c];
                    int sg = torque_sign(sid, obs, c);
                    int agree = (s > 0) ? sg : (s < 0 ? -sg : 0);
                    if (agree > best_agree) {
                        best_agree = agree;
                        n_best = 1;
                        torque_pick = c;
                    } else if (agree == best_agree) {
                        n_best++;
                    }
                }
            }
            if (obs->motor_cmd_valid && n_best == 1) {
                named = torque_pick;
                v.evidence = MN_SLIP_EV_TORQUE;
                strong = 1;
            } else if (obs->setpoint_valid) {
                /* Cue 2: the RPM loop drives a wheel that lost grip to its setpoint while the
                 * gripping wheels lag under load: the slipping wheel is the candidate closest to
                 * its setpoint (smallest e_c^2, e = measured - setpoint). */
                mn_real_t cost_best = 0, cost_second = 0, s2 = 0;
                int pick = -1, have_second = 0;
                for (int c = 0; c < MN_WHEEL_COUNT; c++) {
                    if (v.candidate_mask & (1u << c)) {
                        mn_real_t s = v.residual_radps * sid->inv_null[c];
                        mn_real_t e = w[c] - obs->setpoint_radps[c];
                        mn_real_t cost = e * e;
                        if (pick < 0 || cost < cost_best) {
                            if (pick >= 0) {
                                cost_second = cost_best;
                                have_second = 1;
                            }
                            cost_best = cost;
                            pick = c;
                            s2 = s * s;
                        } else if (!have_second || cost < cost_second) {
                            cost_second = cost;
                            have_second = 1;
                        }
                    }
                }
                int clear = have_second && (cost_second - cost_best) > MN_SLIP_TRACKING_MARGIN * s2;
                if (!clear && sid->hold_left > 0 && sid->last_wheel >= 0 &&
                    (v.candidate_mask & (1u << sid->last_wheel))) {
                    named = sid->last_wheel;
                    v.evidence = MN_SLIP_EV_HISTORY;
                } else {
                    named = pick;
                    v.evidence = MN_SLIP_EV_TRACKING;
                    strong = clear;
                }
            } else if (sid->hold_left > 0 && sid->last_wheel >= 0 && (v.candidate_mask & (1u << sid->last_wheel))) {
                named = sid->last_wheel;
                v.evidence = MN_SLIP_EV_HISTORY;
            } else {
                v.evidence = MN_SLIP_EV_NO_INFO;
            }
        } else {
            named = -1;
            v.evidence = MN_SLIP_EV_NO_INFO;
        }
    }

    if (named >= 0) {
        v.slip_wheel = (int8_t)named;
        v.slip_mask = (uint8_t)(1u << named);
        v.slip_radps = v.residual_radps * sid->inv_null[named];
        mn__translation(kin->triplet[named], w, &v.chassis);
        v.chassis.omega_radps = v.triplet_omega_radps[named];
    } else {
        mn__translation(kin->fwd, w, &v.chassis);
        mn_real_t om = 0;
        for (int i = 0; i < MN_WHEEL_COUNT; i++) {
            om += kin->fwd[2][i] * w[i];
        }
        v.chassis.omega_radps = om;
    }

    /* History: a wheel named on strong evidence is kept for hold_updates ambiguous updates. */
    if (strong) {
        sid->last_wheel = (int8_t)named;
        sid->hold_left = sid->cfg.hold_updates;
    } else if (sid->hold_left > 0) {
        sid->hold_left--;
        if (sid->hold_left == 0) {
            sid->last_wheel = -1;
        }
    }
    *out = v;
    return MN_OK;
}
