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

/* Torque-magnitude cue: one wheel must be pushed this many times harder than the other. */
#ifndef MN_SLIP_TORQUE_RATIO
#define MN_SLIP_TORQUE_RATIO MN_R(1.5)
#endif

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
    cfg->pair_threshold_radps = MN_R(1.0);
    cfg->gyro_tolerance_radps = MN_R(0.05);
    cfg->wheel_free_speed_radps = MN_SLIP_FREE_SPEED_DEFAULT;
    cfg->torque_deadband = MN_R(0.02);
    cfg->hold_updates = 5;
    cfg->load_accel_mps2 = 0; /* off: see docs/derivations/slip.md (measured no better than chance) */
    return MN_OK;
}

static mn_status_t check_config(const mn_slip_config_t *cfg)
{
    if (!mn_is_finite(cfg->residual_threshold_radps) || !mn_is_finite(cfg->pair_threshold_radps) ||
        !mn_is_finite(cfg->gyro_tolerance_radps) ||
        !mn_is_finite(cfg->wheel_free_speed_radps) || !mn_is_finite(cfg->torque_deadband) ||
        !mn_is_finite(cfg->load_accel_mps2)) {
        return MN_ERR_NONFINITE;
    }
    if (!(cfg->residual_threshold_radps > 0) || !(cfg->pair_threshold_radps > 0) || !(cfg->gyro_tolerance_radps > 0) ||
        !(cfg->wheel_free_speed_radps >= 0) || !(cfg->torque_deadband >= 0) || !(cfg->load_accel_mps2 >= 0)) {
        return MN_ERR_RANGE;
    }
    return MN_OK;
}

/* Pairwise mode: split the four wheels into two pairs whose translation rows are parallel (the
 * mecanum diagonals), with an invertible 2x2 system of one row per pair. */
static void find_pairs(mn_slip_id_t *s, const mn_kinematics_t *kin)
{
    static const uint8_t splits[3][4] = {{0, 1, 2, 3}, {0, 2, 1, 3}, {0, 3, 1, 2}};
    const mn_real_t eps = MN_R(1e-4);
    s->pairwise = false;
    for (int k = 0; k < 3 && !s->pairwise; k++) {
        int ok = 1;
        for (int p = 0; p < 2 && ok; p++) {
            const mn_real_t *a = kin->inv[splits[k][2 * p]], *b = kin->inv[splits[k][2 * p + 1]];
            mn_real_t aa = a[0] * a[0] + a[1] * a[1], bb = b[0] * b[0] + b[1] * b[1];
            mn_real_t cr = a[0] * b[1] - a[1] * b[0];
            if (!(aa > 0) || !(bb > 0) || !(cr * cr <= eps * eps * aa * bb)) {
                ok = 0;
                break;
            }
            s->pair[p][0] = splits[k][2 * p];
            s->pair[p][1] = splits[k][2 * p + 1];
            s->pair_lambda[p] = (a[0] * b[0] + a[1] * b[1]) / aa;
            s->pair_inv_lambda[p] = MN_R(1.0) / s->pair_lambda[p];
            s->pair_c[p] = b[2] - s->pair_lambda[p] * a[2];
            s->pair_e[p] = MN_R(0.5) * (a[2] + b[2] * s->pair_inv_lambda[p]);
            s->pair_unit[p] = mn_fabs(s->pair_lambda[p] - MN_R(1.0)) < MN_R(1e-6);
        }
        if (!ok) {
            continue;
        }
        const mn_real_t *r0 = kin->inv[s->pair[0][0]], *r1 = kin->inv[s->pair[1][0]];
        mn_real_t det = r0[0] * r1[1] - r0[1] * r1[0];
        mn_real_t n0 = r0[0] * r0[0] + r0[1] * r0[1], n1 = r1[0] * r1[0] + r1[1] * r1[1];
        if (!(det * det > eps * eps * n0 * n1)) {
            continue;
        }
        mn_real_t k_det = MN_R(1.0) / det;
        s->pair_solve[0][0] = r1[1] * k_det;
        s->pair_solve[0][1] = -r0[1] * k_det;
        s->pair_solve[1][0] = -r1[0] * k_det;
        s->pair_solve[1][1] = r0[0] * k_det;
        s->pairwise = true;
    }
    /* pair_tri: the triplet that excludes a wheel m of the other pair holds both wheels i, j of
     * this pair, so its exact solution v_k has inv[i] . v_k = w_i and inv[j] . v_k = w_j; the
     * translation parts cancel in w_j - lambda w_i = (inv[j][2] - lambda inv[i][2]) omega_k =
     * c omega_k, hence d = (w_j - lambda w_i) - c g = c (omega_k - g) = c mismatch_k: one multiply
     * (docs/derivations/slip.md). Used when triplet k is observable and its rotation row is
     * c^-1 (e_j - lambda e_i) to rounding (the pairs exactly parallel). */
    s->pair_tri[0] = s->pair_tri[1] = -1;
    for (int p = 0; s->pairwise && p < 2; p++) {
        const int i = s->pair[p][0], j = s->pair[p][1];
        for (int q = 0; q < 2; q++) {
            const int m = s->pair[1 - p][q];
            if (!(kin->triplet_mask & (1u << m)) || !(mn_fabs(s->pair_c[p]) > 0)) {
                continue;
            }
            const mn_real_t *row = kin->triplet[m][2];
            bool eq = true;
            for (int c = 0; c < MN_WHEEL_COUNT; c++) {
                mn_real_t want = c == j ? MN_R(1.0) : (c == i ? -s->pair_lambda[p] : 0);
                eq = eq && mn_fabs(s->pair_c[p] * row[c] - want) <= MN_R(1e-5) * (MN_R(1.0) + mn_fabs(s->pair_lambda[p]));
            }
            if (eq) {
                s->pair_tri[p] = (int8_t)m;
                break;
            }
        }
    }
    /* pair_ls: with no wheel named, the pairs' means give the least-squares translation exactly
     * when e_0 = e_1 = 0 and pair_solve . (pair means) = fwd[0..1] (the mecanum X layout); the
     * odometry then takes the translation from the counts. Not with the load cue (it needs the
     * verdict's translation of every update). */
    s->pair_ls = false;
    if (s->pairwise && !(s->cfg.load_accel_mps2 > 0)) {
        bool eq = true;
        mn_real_t scale = 0;
        for (int r = 0; r < 2; r++) {
            for (int c = 0; c < MN_WHEEL_COUNT; c++) {
                scale = mn_fabs(kin->fwd[r][c]) > scale ? mn_fabs(kin->fwd[r][c]) : scale;
            }
        }
        for (int p = 0; p < 2; p++) {
            const mn_real_t *a = kin->inv[s->pair[p][0]], *b = kin->inv[s->pair[p][1]];
            eq = eq && mn_fabs(s->pair_e[p]) <= MN_R(1e-6) * (mn_fabs(a[2]) + mn_fabs(b[2]));
        }
        for (int r = 0; r < 2 && eq; r++) {
            for (int c = 0; c < MN_WHEEL_COUNT; c++) {
                mn_real_t m = 0;
                for (int p = 0; p < 2; p++) {
                    if (c == s->pair[p][0]) {
                        m += s->pair_solve[r][p] * MN_R(0.5);
                    } else if (c == s->pair[p][1]) {
                        m += s->pair_solve[r][p] * MN_R(0.5) * s->pair_inv_lambda[p];
                    }
                }
                eq = eq && mn_fabs(m - kin->fwd[r][c]) <= MN_R(1e-5) * scale;
            }
        }
        s->pair_ls = eq;
        /* naming a wheel of pair p replaces the pair's mean beta_p by its gripping wheel's
         * translation: beta_p changes by +d_p / (2 lambda) (wheel i named) or -d_p / (2 lambda)
         * (wheel j named; the rotation terms cancel for any e_p, docs/derivations/slip.md), so
         * the translation changes by pair_solve[.][p] d_p / (2 lambda) */
        for (int p = 0; p < 2; p++) {
            for (int r = 0; r < 2; r++) {
                s->pair_q[p][r] = s->pair_solve[r][p] * MN_R(0.5) * s->pair_inv_lambda[p];
            }
        }
    }
    s->pair_last[0] = s->pair_last[1] = -1;
    s->pair_hold[0] = s->pair_hold[1] = 0;
    /* Load transfer on a rigid chassis: the normal-load change of wheel c under acceleration
     * (a_x, a_y) is ~ -m h (a_x x_c / sum x^2 + a_y y_c / sum y^2) (a plane through the contacts). */
    mn_real_t sxx = 0, syy = 0;
    for (int c = 0; c < MN_WHEEL_COUNT; c++) {
        sxx += kin->wheel[c].x_m * kin->wheel[c].x_m;
        syy += kin->wheel[c].y_m * kin->wheel[c].y_m;
    }
    for (int c = 0; c < MN_WHEEL_COUNT; c++) {
        s->load_x[c] = sxx > 0 ? kin->wheel[c].x_m / sxx : 0;
        s->load_y[c] = syy > 0 ? kin->wheel[c].y_m / syy : 0;
    }
    s->prev_vx_mps = s->prev_vy_mps = 0;
    s->have_prev = false;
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
    find_pairs(&s, kin);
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
    sid->pair_last[0] = sid->pair_last[1] = -1;
    sid->pair_hold[0] = sid->pair_hold[1] = 0;
    sid->have_prev = false;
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
    if (!mn_is_finite(obs->dt_s)) {
        return MN_ERR_NONFINITE;
    }
    if (obs->dt_s < 0) {
        return MN_ERR_RANGE;
    }
    return MN_OK;
}

/* Drive torque of wheel i in units of the stall torque at full duty. DC motor: current ~
 * (V duty - ke w) / R, i.e. proportional to duty - w / w_free. */
static mn_real_t torque_of(const mn_slip_id_t *sid, const mn__slip_in_t *in, int i)
{
    return mn__abs_key(sid->inv_free_speed) != 0 ? in->cmd[i] - in->w[i] * sid->inv_free_speed : in->cmd[i];
}

/* Sign of the drive torque of wheel i: +1, -1, or 0 when unknown / inside the deadband. */
static int torque_sign(const mn_slip_id_t *sid, const mn__slip_in_t *in, int i)
{
    if (in->cmd == NULL) {
        return 0;
    }
    mn_real_t t = torque_of(sid, in, i);
    if (!mn__abs_gt(t, sid->cfg.torque_deadband)) {
        return 0;
    }
    return mn__bits(t) >= 0 ? 1 : -1;
}

/* +1 when slip s has the sign of torque sign sg, -1 when the opposite, 0 when unknown. */
static int agreement(mn_real_t s, int sg)
{
    if (mn__abs_key(s) == 0) {
        return 0;
    }
    return mn__bits(s) >= 0 ? sg : -sg;
}

int mn__slip_pair_history(const mn_slip_id_t *sid, int p, uint8_t *evidence)
{
    const int last = sid->pair_last[p];
    if (sid->pair_hold[p] > 0 && (last == sid->pair[p][0] || last == sid->pair[p][1])) {
        *evidence = MN_SLIP_EV_HISTORY;
        return last;
    }
    *evidence = MN_SLIP_EV_NO_INFO;
    return -1;
}

int mn__slip_pair_tracking(const mn_slip_id_t *sid, int p, const mn_real_t *e, const mn_real_t s2[2],
                           uint8_t *evidence)
{
    if (e == NULL) {
        return mn__slip_pair_history(sid, p, evidence);
    }
    const mn_real_t ca = e[0] * e[0], cb = e[1] * e[1];
    const int k = ca <= cb ? 0 : 1;
    const int clear = mn_fabs(ca - cb) > MN_SLIP_TRACKING_MARGIN * s2[k];
    if (!clear) {
        const int h = mn__slip_pair_history(sid, p, evidence);
        if (h >= 0) {
            return h;
        }
    }
    *evidence = (uint8_t)(MN_SLIP_EV_TRACKING | (clear ? MN__STRONG : 0));
    return sid->pair[p][k];
}

/* Name the slipping wheel of a pair (a, b), whose slips under each hypothesis are sa, sb. */

MN__NOINLINE static int decide_pair(const mn_slip_id_t *sid, const mn__slip_in_t *in, int p, mn_real_t sa, mn_real_t sb,
                                    const mn_real_t *accel, uint8_t *evidence)
{
    /* few arguments: all in registers on the AVR; the clear-decision flag is bit 7 of *evidence */
    const int a = sid->pair[p][0], b = sid->pair[p][1];
    if (in->cmd != NULL) {
        int ga = agreement(sa, torque_sign(sid, in, a)), gb = agreement(sb, torque_sign(sid, in, b));
        if (ga != gb) {
            *evidence = MN_SLIP_EV_TORQUE | MN__STRONG;
            return ga > gb ? a : b;
        }
        if (ga > 0) {
            /* both slip in the sense of their torque (the pair is driven in opposite senses): the
             * wheel pushed harder is the one whose demand exceeded its friction limit */
            mn_real_t ta = mn_fabs(torque_of(sid, in, a)), tb = mn_fabs(torque_of(sid, in, b));
            if (ta > MN_SLIP_TORQUE_RATIO * tb || tb > MN_SLIP_TORQUE_RATIO * ta) {
                *evidence = MN_SLIP_EV_TORQUE_MAG | MN__STRONG;
                return ta >= tb ? a : b;
            }
            /* torques alike: neither tracking nor load transfer is reliable here (plant runs),
             * keep the recent decision or name none (the pair's average = least squares) */
            return mn__slip_pair_history(sid, p, evidence);
        }
    }
    if (accel != NULL) {
        /* the wheel the acceleration unloads slips first */
        mn_real_t ua = accel[0] * sid->load_x[a] + accel[1] * sid->load_y[a];
        mn_real_t ub = accel[0] * sid->load_x[b] + accel[1] * sid->load_y[b];
        *evidence = MN_SLIP_EV_LOAD;
        return ua >= ub ? a : b;
    }
    if (in->sp == NULL) {
        return mn__slip_pair_history(sid, p, evidence);
    }
    const mn_real_t e[2] = {in->w[a] - in->sp[a], in->w[b] - in->sp[b]};
    const mn_real_t s2[2] = {sa * sa, sb * sb};
    return mn__slip_pair_tracking(sid, p, e, s2, evidence);
}

/* Chassis acceleration (robot frame) from the previous estimate: dv/dt + omega x v. Only its
 * direction matters, so dv is used unscaled and the centripetal term times dt. True when it
 * exceeds the load cue's threshold. */
MN__NOINLINE static int load_accel(const mn_slip_id_t *sid, const mn_kinematics_t *kin, const mn__slip_in_t *in,
                                   mn_real_t accel[2])
{
    /* LS translation of this update (independent of the naming) minus the previous estimate */
    const mn_real_t g = in->g;
    mn_chassis_speeds_t ls;
    mn__translation(kin->fwd, in->w, &ls);
    accel[0] = (ls.vx_mps - sid->prev_vx_mps) - g * ls.vy_mps * in->dt_s;
    accel[1] = (ls.vy_mps - sid->prev_vy_mps) + g * ls.vx_mps * in->dt_s;
    mn_real_t lim = sid->cfg.load_accel_mps2 * in->dt_s;
    return accel[0] * accel[0] + accel[1] * accel[1] > lim * lim;
}

/* The verdict's translation from the pairs' gripping wheels (both when none is named) and the
 * gyro's rotation. Out of line: keeps update_pairwise's frame small. */
MN__NOINLINE static void pair_translation(mn_slip_id_t *sid, const mn_kinematics_t *kin, const mn__slip_in_t *in,
                                          const int8_t named_p[2], mn__slip_out_t *v)
{
    const mn_real_t *w = in->w;
    const mn_real_t g = in->g;
    mn_real_t beta[2];
    for (int p = 0; p < 2; p++) {
        /* the pair's translation row . v from its gripping wheel(s) */
        const int i = sid->pair[p][0], j = sid->pair[p][1], named = named_p[p];
        const bool unit = sid->pair_unit[p];
        if (named == i) {
            mn_real_t bj = w[j] - kin->inv[j][2] * g;
            beta[p] = unit ? bj : bj * sid->pair_inv_lambda[p];
        } else if (named == j) {
            beta[p] = w[i] - kin->inv[i][2] * g;
        } else {
            mn_real_t m = MN_R(0.5) * (unit ? w[i] + w[j] : w[i] + w[j] * sid->pair_inv_lambda[p]);
            beta[p] = mn__abs_key(sid->pair_e[p]) != 0 ? m - sid->pair_e[p] * g : m;
        }
    }
    v->chassis.vx_mps = sid->pair_solve[0][0] * beta[0] + sid->pair_solve[0][1] * beta[1];
    v->chassis.vy_mps = sid->pair_solve[1][0] * beta[0] + sid->pair_solve[1][1] * beta[1];
    sid->prev_vx_mps = v->chassis.vx_mps;
    sid->prev_vy_mps = v->chassis.vy_mps;
    sid->have_prev = true;
}

/* Pairwise identification with the gyro's rotation (see slip_id.h). Fills v, updates history. */
MN__NOINLINE static int update_pairwise(mn_slip_id_t *sid, const mn_kinematics_t *kin, const mn__slip_in_t *in, bool allow_ls,
                            mn__slip_out_t *v)
{
    const mn_real_t *w = in->w;
    const mn_real_t g = in->g;
    mn_real_t best_slip = 0;
    int8_t named_p[2];
    mn_real_t accel[2] = {0, 0};
    int have_accel = 0;
    if (sid->have_prev && mn__bits(in->dt_s) > 0 && mn__bits(sid->cfg.load_accel_mps2) > 0) {
        have_accel = load_accel(sid, kin, in, accel);
    }
    for (int p = 0; p < 2; p++) {
        const int i = sid->pair[p][0], j = sid->pair[p][1];
        /* translation part of each wheel's speed b = w - inv[.][2] g (rotation from the gyro);
         * the pair's wheels must agree: d = b_j - lambda b_i, in rad/s of wheel j */
        const bool unit = sid->pair_unit[p];
        mn_real_t d;
        if (sid->pair_tri[p] >= 0) {
            d = sid->pair_c[p] * in->mismatch[sid->pair_tri[p]]; /* = the line below, one multiply */
        } else {
            d = (unit ? w[j] - w[i] : w[j] - sid->pair_lambda[p] * w[i]);
            if (mn__abs_key(sid->pair_c[p]) != 0) {
                d -= sid->pair_c[p] * g;
            }
        }
        v->pair_discrepancy_radps[p] = d;
        int named = -1, strong = 0;
        uint8_t ev = MN_SLIP_EV_NONE;
        mn_real_t slip = 0;
        if (mn__abs_gt(d, sid->cfg.pair_threshold_radps)) {
            v->candidate_mask = (uint8_t)(v->candidate_mask | (1u << i) | (1u << j));
            mn_real_t si = unit ? -d : -d * sid->pair_inv_lambda[p]; /* if i slips: b_i = true + si */
            mn_real_t sj = d;
            named = decide_pair(sid, in, p, si, sj, have_accel ? accel : NULL, &ev);
            strong = (ev & MN__STRONG) != 0;
            ev = (uint8_t)(ev & ~MN__STRONG);
            if (named == i) {
                slip = si;
            } else if (named == j) {
                slip = sj;
            }
        }
        named_p[p] = (int8_t)named;
        if (named >= 0) {
            v->slip_mask = (uint8_t)(v->slip_mask | (1u << named));
            if (v->slip_wheel < 0 || mn__abs_key(slip) > mn__abs_key(best_slip)) {
                v->slip_wheel = (int8_t)named;
                v->slip_radps = slip;
                v->evidence = ev;
                best_slip = slip;
            }
        } else if (ev == MN_SLIP_EV_NO_INFO && v->evidence == MN_SLIP_EV_NONE) {
            v->evidence = ev;
        }
        mn__slip_pair_hold(sid, p, named, strong);
    }
    v->chassis.omega_radps = g;
    if (allow_ls && sid->pair_ls) {
        /* both pairs' means give the least-squares translation (see pair_ls); a named wheel
         * changes it by pair_q d */
        if (named_p[0] < 0 && named_p[1] < 0) {
            return MN__CHASSIS_LS;
        }
        mn_real_t cx = 0, cy = 0;
        bool any = false;
        for (int p = 0; p < 2; p++) {
            if (named_p[p] >= 0) {
                mn_real_t d = v->pair_discrepancy_radps[p];
                if (named_p[p] == sid->pair[p][1]) {
                    d = -d;
                }
                mn_real_t qx = sid->pair_q[p][0] * d, qy = sid->pair_q[p][1] * d;
                cx = any ? cx + qx : qx;
                cy = any ? cy + qy : qy;
                any = true;
            }
        }
        v->chassis.vx_mps = cx;
        v->chassis.vy_mps = cy;
        return MN__CHASSIS_LS_PLUS;
    }
    pair_translation(sid, kin, in, named_p, v);
    return MN__CHASSIS_FULL;
}

MN__NOINLINE static int single_slip(mn_slip_id_t *sid, const mn_kinematics_t *kin, const mn__slip_in_t *in,
                                    bool allow_ls, mn__slip_out_t *vp);

int mn__slip_id_decide(mn_slip_id_t *sid, const mn_kinematics_t *kin, const mn__slip_in_t *in, bool allow_ls,
                       mn__slip_out_t *vp)
{
    vp->candidate_mask = 0;
    vp->slip_mask = 0;
    vp->slip_wheel = -1;
    vp->evidence = MN_SLIP_EV_NONE;
    vp->slip_radps = 0;
    vp->pair_discrepancy_radps[0] = vp->pair_discrepancy_radps[1] = 0;

    if (!(sid->pairwise && in->gyro_valid)) {
        return single_slip(sid, kin, in, allow_ls, vp);
    }
    return update_pairwise(sid, kin, in, allow_ls, vp);
}

bool mn__slip_id_quiet(mn_slip_id_t *sid, const mn_real_t mismatch[MN_WHEEL_COUNT])
{
    if (!(sid->pairwise && sid->pair_ls && sid->pair_tri[0] >= 0 && sid->pair_tri[1] >= 0)) {
        return false;
    }
    const mn_real_t d0 = sid->pair_c[0] * mismatch[sid->pair_tri[0]];
    const mn_real_t d1 = sid->pair_c[1] * mismatch[sid->pair_tri[1]];
    if (mn__abs_gt(d0, sid->cfg.pair_threshold_radps) || mn__abs_gt(d1, sid->cfg.pair_threshold_radps)) {
        return false;
    }
    mn__slip_pair_hold(sid, 0, -1, false);
    mn__slip_pair_hold(sid, 1, -1, false);
    return true;
}

/* Layouts without two parallel pairs, or no gyro: the single-slip rule on the residual. */
MN__NOINLINE static int single_slip(mn_slip_id_t *sid, const mn_kinematics_t *kin, const mn__slip_in_t *in,
                                    bool allow_ls, mn__slip_out_t *vp)
{
    const mn_real_t *w = in->w;
    int named = -1, strong = 0;
    bool ls = false;
    if (mn__abs_gt(in->residual, sid->cfg.residual_threshold_radps)) {
        /* Candidates: wheels the residual can see whose triplet matches the gyro best. */
        mn_real_t best = 0;
        int have_best = 0;
        for (int k = 0; k < MN_WHEEL_COUNT; k++) {
            if (sid->inv_null[k] != 0 && (kin->triplet_mask & (1u << k))) {
                mn_real_t m = mn_fabs(in->mismatch[k]);
                if (!have_best || m < best) {
                    best = m;
                    have_best = 1;
                }
            }
        }
        int ncand = 0;
        for (int k = 0; k < MN_WHEEL_COUNT && have_best; k++) {
            if (sid->inv_null[k] != 0 && (kin->triplet_mask & (1u << k)) &&
                (!in->gyro_valid || mn_fabs(in->mismatch[k]) <= best + sid->cfg.gyro_tolerance_radps)) {
                vp->candidate_mask = (uint8_t)(vp->candidate_mask | (1u << k));
                named = k;
                ncand++;
            }
        }
        if (ncand == 1 && in->gyro_valid) {
            vp->evidence = MN_SLIP_EV_GYRO;
            strong = 1;
        } else if (ncand > 1) {
            named = -1;
            /* Cue 1: torque direction. Under hypothesis c the slip of wheel c is residual / n_c;
             * it must have the sign of wheel c's torque. Agreement +1, unknown 0, contradiction -1;
             * a unique best agreement names the wheel. */
            int best_agree = -2, n_best = 0, torque_pick = -1;
            mn_real_t best_mag = 0, second_mag = 0;
            for (int c = 0; c < MN_WHEEL_COUNT; c++) {
                if (vp->candidate_mask & (1u << c)) {
                    mn_real_t s = in->residual * sid->inv_null[c];
                    int sg = torque_sign(sid, in, c);
                    int agree = (s > 0) ? sg : (s < 0 ? -sg : 0);
                    mn_real_t mag = (in->cmd != NULL) ? mn_fabs(torque_of(sid, in, c)) : 0;
                    if (agree > best_agree) {
                        best_agree = agree;
                        n_best = 1;
                        torque_pick = c;
                        best_mag = mag;
                        second_mag = 0;
                    } else if (agree == best_agree) {
                        n_best++;
                        if (mag > best_mag) {
                            second_mag = best_mag;
                            best_mag = mag;
                            torque_pick = c;
                        } else if (mag > second_mag) {
                            second_mag = mag;
                        }
                    }
                }
            }
            const int torque_alike = (in->cmd != NULL) && n_best > 1 && best_agree > 0 &&
                                     !(best_mag > MN_SLIP_TORQUE_RATIO * second_mag);
            if ((in->cmd != NULL) && (n_best == 1 || (best_agree > 0 && !torque_alike))) {
                /* unique best agreement, else (several agree) the wheel pushed clearly hardest */
                vp->evidence = n_best == 1 ? MN_SLIP_EV_TORQUE : MN_SLIP_EV_TORQUE_MAG;
                named = torque_pick;
                strong = 1;
            } else if (torque_alike) {
                /* as in the pairwise rule: keep the recent decision or name none */
                if (sid->hold_left > 0 && sid->last_wheel >= 0 && (vp->candidate_mask & (1u << sid->last_wheel))) {
                    named = sid->last_wheel;
                    vp->evidence = MN_SLIP_EV_HISTORY;
                } else {
                    vp->evidence = MN_SLIP_EV_NO_INFO;
                }
            } else if ((in->sp != NULL)) {
                /* Cue 2: the RPM loop drives a wheel that lost grip to its setpoint while the
                 * gripping wheels lag under load: the slipping wheel is the candidate closest to
                 * its setpoint (smallest e_c^2, e = measured - setpoint). */
                mn_real_t cost_best = 0, cost_second = 0, s2 = 0;
                int pick = -1, have_second = 0;
                for (int c = 0; c < MN_WHEEL_COUNT; c++) {
                    if (vp->candidate_mask & (1u << c)) {
                        mn_real_t s = in->residual * sid->inv_null[c];
                        mn_real_t e = w[c] - in->sp[c];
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
                    (vp->candidate_mask & (1u << sid->last_wheel))) {
                    named = sid->last_wheel;
                    vp->evidence = MN_SLIP_EV_HISTORY;
                } else {
                    named = pick;
                    vp->evidence = MN_SLIP_EV_TRACKING;
                    strong = clear;
                }
            } else if (sid->hold_left > 0 && sid->last_wheel >= 0 && (vp->candidate_mask & (1u << sid->last_wheel))) {
                named = sid->last_wheel;
                vp->evidence = MN_SLIP_EV_HISTORY;
            } else {
                vp->evidence = MN_SLIP_EV_NO_INFO;
            }
        } else {
            named = -1;
            vp->evidence = MN_SLIP_EV_NO_INFO;
        }
    }

    if (named >= 0) {
        vp->slip_wheel = (int8_t)named;
        vp->slip_mask = (uint8_t)(1u << named);
        vp->slip_radps = in->residual * sid->inv_null[named];
        mn__translation(kin->triplet[named], w, &vp->chassis);
        vp->chassis.omega_radps = in->omega[named];
    } else {
        if (allow_ls) {
            ls = true;
        } else {
            mn__translation(kin->fwd, w, &vp->chassis);
        }
        mn_real_t om = 0;
        for (int i = 0; i < MN_WHEEL_COUNT; i++) {
            om += kin->fwd[2][i] * w[i];
        }
        vp->chassis.omega_radps = om;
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
    return ls ? MN__CHASSIS_LS : MN__CHASSIS_FULL;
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
    mn_slip_verdict_t v;
    mn__consistency(kin, obs->wheel_radps, obs->gyro_rate_radps, obs->gyro_valid, &v.residual_radps,
                    v.triplet_omega_radps, v.gyro_mismatch_radps);
    const mn__slip_in_t in = {obs->wheel_radps,
                              obs->setpoint_valid ? obs->setpoint_radps : NULL,
                              obs->motor_cmd_valid ? obs->motor_cmd : NULL,
                              obs->gyro_rate_radps,
                              obs->gyro_valid,
                              obs->dt_s,
                              v.residual_radps,
                              v.triplet_omega_radps,
                              v.gyro_mismatch_radps};
    mn__slip_out_t o;
    (void)mn__slip_id_decide(sid, kin, &in, false, &o);
    v.candidate_mask = o.candidate_mask;
    v.slip_mask = o.slip_mask;
    v.slip_wheel = o.slip_wheel;
    v.evidence = o.evidence;
    v.slip_radps = o.slip_radps;
    v.pair_discrepancy_radps[0] = o.pair_discrepancy_radps[0];
    v.pair_discrepancy_radps[1] = o.pair_discrepancy_radps[1];
    v.chassis = o.chassis;
    *out = v;
    return MN_OK;
}
