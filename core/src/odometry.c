/*
 * odometry.c - dead reckoning from encoder counts and a gyro (see mecanav/odometry.h and
 * docs/derivations/odometry.md).
 *
 * Cost per update (AVR soft float): one division (1/dt), one sin/cos pair of the heading, the
 * residual and the four triplet rotations (zeros skipped), one 2x4 translation product; no other
 * trig (the arc factors sin(d)/d and (1-cos d)/d use their Taylor series for small steps).
 */
#include "mecanav/odometry.h"

#include "mn_math.h"
#include "odom_common.h"

/* THE map from the paper's V1..V4 to mecanav's wheel order (derivation in odometry.h and
 * docs/derivations/kinematics.md): V_n = sign * r * w_wheel / sqrt(2). */
const mn_paper_wheel_t mn_paper_wheel_map[MN_WHEEL_COUNT] = {
    {MN_WHEEL_FL, -1}, /* V1 */
    {MN_WHEEL_RL, -1}, /* V2 */
    {MN_WHEEL_RR, +1}, /* V3 */
    {MN_WHEEL_FR, +1}, /* V4 */
};

/* |heading step| below which the arc factors use their series (error far below the precision). */
#define MN_ODOM_SERIES_MAX_RAD MN_R(0.25)

/* Two mismatches closer than this are a tie in the paper's closest-triplet rule. */
#if MN_REAL_IS_FLOAT
#define MN_ODOM_TIE_RADPS MN_R(1e-5)
#else
#define MN_ODOM_TIE_RADPS MN_R(1e-9)
#endif

mn_status_t mn_odom_rad_per_count(const mn_encoder_config_t *enc, mn_real_t *rad_per_count)
{
    if (enc == NULL || rad_per_count == NULL) {
        return MN_ERR_NULL;
    }
    if (!mn_is_finite(enc->gear_ratio)) {
        return MN_ERR_NONFINITE;
    }
    if (enc->counts_per_turn <= 0 || !(enc->decoding == 1 || enc->decoding == 2 || enc->decoding == 4) ||
        !(enc->gear_ratio > 0)) {
        return MN_ERR_RANGE;
    }
    mn_real_t edges_per_wheel_turn = (mn_real_t)enc->counts_per_turn * (mn_real_t)enc->decoding * enc->gear_ratio;
    mn_real_t k = 2 * MN_PI / edges_per_wheel_turn;
    if (!mn_is_finite(k) || !(k > 0)) {
        return MN_ERR_RANGE;
    }
    *rad_per_count = k;
    return MN_OK;
}

mn_status_t mn_odom_config_default(mn_odom_config_t *cfg)
{
    if (cfg == NULL) {
        return MN_ERR_NULL;
    }
    cfg->mode = MN_ODOM_SLIP_ID;
    cfg->encoder.counts_per_turn = 512;
    cfg->encoder.decoding = 4;
    cfg->encoder.gear_ratio = MN_R(15.0);
    return mn_slip_config_default(&cfg->slip);
}

static bool pose_finite(const mn_pose2d_t *p)
{
    return mn_is_finite(p->x_m) && mn_is_finite(p->y_m) && mn_is_finite(p->theta_rad);
}

mn_status_t mn_odom_init(mn_odometry_t *odom, const mn_kinematics_t *kin, const mn_odom_config_t *cfg,
                         const int32_t counts[MN_WHEEL_COUNT], const mn_pose2d_t *pose)
{
    if (odom == NULL || kin == NULL || cfg == NULL || counts == NULL || pose == NULL) {
        return MN_ERR_NULL;
    }
    if (!pose_finite(pose)) {
        return MN_ERR_NONFINITE;
    }
    if (cfg->mode >= MN_ODOM_MODE_COUNT) {
        return MN_ERR_RANGE;
    }
    mn_odometry_t o;
    mn_status_t st = mn_odom_rad_per_count(&cfg->encoder, &o.rad_per_count);
    if (st != MN_OK) {
        return st;
    }
    st = mn_slip_id_init(&o.slip, kin, &cfg->slip);
    if (st != MN_OK) {
        return st;
    }
    o.kin = kin;
    o.cfg = *cfg;
    for (int i = 0; i < MN_WHEEL_COUNT; i++) {
        o.last_counts[i] = counts[i];
    }
    o.pose = *pose;
    o.pose.theta_rad = mn_wrap_angle(pose->theta_rad);
    o.initialised = true;
    *odom = o;
    return MN_OK;
}

mn_status_t mn_odom_reset(mn_odometry_t *odom, const int32_t counts[MN_WHEEL_COUNT], const mn_pose2d_t *pose)
{
    if (odom == NULL || counts == NULL || pose == NULL) {
        return MN_ERR_NULL;
    }
    if (!odom->initialised) {
        return MN_ERR_STATE;
    }
    if (!pose_finite(pose)) {
        return MN_ERR_NONFINITE;
    }
    for (int i = 0; i < MN_WHEEL_COUNT; i++) {
        odom->last_counts[i] = counts[i];
    }
    odom->pose = *pose;
    odom->pose.theta_rad = mn_wrap_angle(pose->theta_rad);
    (void)mn_slip_id_reset(&odom->slip);
    return MN_OK;
}

mn_status_t mn_odom_set_mode(mn_odometry_t *odom, mn_odom_mode_t mode)
{
    if (odom == NULL) {
        return MN_ERR_NULL;
    }
    if (!odom->initialised) {
        return MN_ERR_STATE;
    }
    if ((unsigned)mode >= MN_ODOM_MODE_COUNT) {
        return MN_ERR_RANGE;
    }
    odom->cfg.mode = (uint8_t)mode;
    (void)mn_slip_id_reset(&odom->slip);
    return MN_OK;
}

mn_status_t mn_odom_get_pose(const mn_odometry_t *odom, mn_pose2d_t *pose)
{
    if (odom == NULL || pose == NULL) {
        return MN_ERR_NULL;
    }
    if (!odom->initialised) {
        return MN_ERR_STATE;
    }
    *pose = odom->pose;
    return MN_OK;
}

/* Heading wrap for a small step (no fmod in the usual case). */
static mn_real_t wrap_step(mn_real_t a)
{
    if (a >= MN_PI) {
        a -= 2 * MN_PI;
    } else if (a < -MN_PI) {
        a += 2 * MN_PI;
    }
    if (a >= MN_PI || a < -MN_PI) {
        a = mn_wrap_angle(a);
    }
    return a;
}

/* Exact arc, no checks. Robot-frame displacement dx, dy over a heading change dth. */
static void integrate(mn_pose2d_t *p, mn_real_t dx, mn_real_t dy, mn_real_t dth)
{
    mn_real_t a, b; /* a = sin(d)/d, b = (1 - cos(d))/d */
    if (mn_fabs(dth) < MN_ODOM_SERIES_MAX_RAD) {
        mn_real_t t = dth * dth;
#if MN_REAL_IS_FLOAT
        a = MN_R(1.0) - t * (MN_R(1.0) / 6 - t * (MN_R(1.0) / 120));
        b = dth * (MN_R(0.5) - t * (MN_R(1.0) / 24 - t * (MN_R(1.0) / 720)));
#else
        a = 1.0 - t * (1.0 / 6 - t * (1.0 / 120 - t * (1.0 / 5040 - t * (1.0 / 362880))));
        b = dth * (0.5 - t * (1.0 / 24 - t * (1.0 / 720 - t * (1.0 / 40320 - t * (1.0 / 3628800)))));
#endif
    } else {
        a = mn_sin(dth) / dth;
        b = (MN_R(1.0) - mn_cos(dth)) / dth;
    }
    mn_real_t lx = a * dx - b * dy;
    mn_real_t ly = b * dx + a * dy;
    mn_real_t c = mn_cos(p->theta_rad), s = mn_sin(p->theta_rad);
    p->x_m += c * lx - s * ly;
    p->y_m += s * lx + c * ly;
    p->theta_rad = wrap_step(p->theta_rad + dth);
}

mn_status_t mn_odom_integrate_twist(mn_pose2d_t *pose, const mn_chassis_speeds_t *twist, mn_real_t dt_s)
{
    if (pose == NULL || twist == NULL) {
        return MN_ERR_NULL;
    }
    if (!pose_finite(pose) || !mn_is_finite(twist->vx_mps) || !mn_is_finite(twist->vy_mps) ||
        !mn_is_finite(twist->omega_radps) || !mn_is_finite(dt_s)) {
        return MN_ERR_NONFINITE;
    }
    if (!(dt_s > 0)) {
        return MN_ERR_RANGE;
    }
    mn_pose2d_t p = *pose;
    integrate(&p, twist->vx_mps * dt_s, twist->vy_mps * dt_s, twist->omega_radps * dt_s);
    if (!pose_finite(&p)) {
        return MN_ERR_NONFINITE;
    }
    *pose = p;
    return MN_OK;
}

/* counts - last modulo 2^32 as a signed delta, without implementation-defined conversions. */
static int32_t count_delta(int32_t now, int32_t last)
{
    uint32_t u = (uint32_t)now - (uint32_t)last;
    if (u <= (uint32_t)INT32_MAX) {
        return (int32_t)u;
    }
    return -(int32_t)(~u) - 1;
}

static mn_status_t check_input(const mn_odom_input_t *in, mn_real_t dt_s)
{
    if (!mn_is_finite(dt_s)) {
        return MN_ERR_NONFINITE;
    }
    if (!(dt_s > 0)) {
        return MN_ERR_RANGE;
    }
    if (in->gyro_valid && !mn_is_finite(in->gyro_rate_radps)) {
        return MN_ERR_NONFINITE;
    }
    if (in->setpoint_valid && !mn__all_finite(in->setpoint_radps, MN_WHEEL_COUNT)) {
        return MN_ERR_NONFINITE;
    }
    if (in->motor_cmd_valid) {
        if (!mn__all_finite(in->motor_cmd, MN_WHEEL_COUNT)) {
            return MN_ERR_NONFINITE;
        }
        for (int i = 0; i < MN_WHEEL_COUNT; i++) {
            if (!(mn_fabs(in->motor_cmd[i]) <= MN_R(1.0))) {
                return MN_ERR_RANGE;
            }
        }
    }
    return MN_OK;
}

mn_status_t mn_odom_update(mn_odometry_t *odom, const mn_odom_input_t *in, mn_real_t dt_s,
                           mn_odom_report_t *report)
{
    if (odom == NULL || in == NULL) {
        return MN_ERR_NULL;
    }
    if (!odom->initialised || odom->kin == NULL) {
        return MN_ERR_STATE;
    }
    mn_status_t st = check_input(in, dt_s);
    if (st != MN_OK) {
        return st;
    }
    const mn_kinematics_t *kin = odom->kin;
    mn_odom_report_t r;
    mn_real_t inv_dt = MN_R(1.0) / dt_s;
    if (!mn_is_finite(inv_dt)) {
        return MN_ERR_RANGE; /* dt so small that 1/dt overflows */
    }
    mn_real_t k = odom->rad_per_count * inv_dt;
    for (int i = 0; i < MN_WHEEL_COUNT; i++) {
        r.wheel_radps[i] = (mn_real_t)count_delta(in->counts[i], odom->last_counts[i]) * k;
    }
    const bool gyro = in->gyro_valid;
    uint8_t mode = odom->cfg.mode;
    if (!gyro) {
        mode = MN_ODOM_WHEELS;
    }
    r.slip_mask = 0;
    r.slip_wheel = -1;
    r.triplet_used = -1;
    r.evidence = MN_SLIP_EV_NONE;
    r.mode_used = mode;
    r.gyro_used = false;

    mn_slip_id_t sid = odom->slip; /* committed only on success */
    if (mode == MN_ODOM_SLIP_ID) {
        mn_slip_obs_t obs;
        mn_slip_verdict_t v;
        for (int i = 0; i < MN_WHEEL_COUNT; i++) {
            obs.wheel_radps[i] = r.wheel_radps[i];
            obs.setpoint_radps[i] = in->setpoint_valid ? in->setpoint_radps[i] : 0;
            obs.motor_cmd[i] = in->motor_cmd_valid ? in->motor_cmd[i] : 0;
        }
        obs.gyro_rate_radps = in->gyro_rate_radps;
        obs.gyro_valid = true;
        obs.setpoint_valid = in->setpoint_valid;
        obs.motor_cmd_valid = in->motor_cmd_valid;
        obs.dt_s = dt_s;
        st = mn_slip_id_update(&sid, kin, &obs, &v);
        if (st != MN_OK) {
            return st;
        }
        r.residual_radps = v.residual_radps;
        for (int i = 0; i < MN_WHEEL_COUNT; i++) {
            r.triplet_omega_radps[i] = v.triplet_omega_radps[i];
            r.gyro_mismatch_radps[i] = v.gyro_mismatch_radps[i];
        }
        r.slip_mask = v.slip_mask;
        r.slip_wheel = v.slip_wheel;
        r.triplet_used = v.slip_wheel;
        r.evidence = v.evidence;
        r.chassis = v.chassis;
    } else {
        mn__consistency(kin, r.wheel_radps, in->gyro_rate_radps, gyro, &r.residual_radps, r.triplet_omega_radps,
                        r.gyro_mismatch_radps);
        const bool slip_seen = mn_fabs(r.residual_radps) > odom->cfg.slip.residual_threshold_radps;
        if (mode == MN_ODOM_PAPER_TRIPLET) {
            /* Paper III.A: the triplet whose R w is closest to R w_gyro; scan in the paper's order
             * (9)..(12), i.e. excluding V1..V4; a later triplet wins only if strictly closer. */
            int best = -1;
            mn_real_t best_m = 0;
            for (int n = 0; n < MN_WHEEL_COUNT; n++) {
                int ex = mn_paper_wheel_map[n].wheel;
                if (!(kin->triplet_mask & (1u << ex))) {
                    continue;
                }
                mn_real_t m = mn_fabs(r.gyro_mismatch_radps[ex]);
                if (best < 0 || m < best_m - MN_ODOM_TIE_RADPS) {
                    best = ex;
                    best_m = m;
                }
            }
            if (best >= 0) {
                mn__translation(kin->triplet[best], r.wheel_radps, &r.chassis);
                r.triplet_used = (int8_t)best;
                if (slip_seen) {
                    r.slip_wheel = (int8_t)best;
                    r.slip_mask = (uint8_t)(1u << best);
                }
            } else {
                mn__translation(kin->fwd, r.wheel_radps, &r.chassis);
            }
        } else {
            mn__translation(kin->fwd, r.wheel_radps, &r.chassis);
        }
        if (mode == MN_ODOM_WHEELS) {
            mn_real_t om = 0;
            for (int i = 0; i < MN_WHEEL_COUNT; i++) {
                om += kin->fwd[2][i] * r.wheel_radps[i];
            }
            r.chassis.omega_radps = om;
        }
    }
    if (mode != MN_ODOM_WHEELS) {
        r.chassis.omega_radps = in->gyro_rate_radps;
        r.gyro_used = true;
    }

    mn_pose2d_t p = odom->pose;
    integrate(&p, r.chassis.vx_mps * dt_s, r.chassis.vy_mps * dt_s, r.chassis.omega_radps * dt_s);
    if (!pose_finite(&p)) {
        return MN_ERR_NONFINITE;
    }
    /* Commit. */
    odom->pose = p;
    odom->slip = sid;
    for (int i = 0; i < MN_WHEEL_COUNT; i++) {
        odom->last_counts[i] = in->counts[i];
    }
    if (report != NULL) {
        *report = r;
    }
    return MN_OK;
}
