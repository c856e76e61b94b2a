/*
 * odometry.c - dead reckoning from encoder counts and a gyro (see mecanav/odometry.h and
 * docs/derivations/odometry.md).
 *
 * Cost per update (AVR soft float; docs/derivations/odometry.md section 4): no division with an
 * unchanged dt (1/dt and the rows' scales are cached), no trig (the heading's cosine and sine are
 * carried and stepped as h + i d u; the arc factors sin(d)/d, (1-cos d)/d come from their Taylor
 * series for small steps; renormalised every 16 updates), the residual and the triplet rotations
 * as integer sums of the count deltas (one conversion and one multiply each), float compares on the
 * bits, the report written in place after the checks.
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

/* Longest update interval accepted (s): bounds every displacement, so finite inputs give a
 * finite pose and an update that passed its checks cannot fail. */
#define MN_ODOM_MAX_DT_S MN_R(60.0)

/* Two mismatches closer than this are a tie in the paper's closest-triplet rule. */
#if MN_REAL_IS_FLOAT
#define MN_ODOM_TIE_RADPS MN_R(1e-5)
#else
#define MN_ODOM_TIE_RADPS MN_R(1e-9)
#endif

static void make_rows(mn_odometry_t *o, const mn_kinematics_t *kin);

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
    cfg->frozen.updates = 10;
    cfg->frozen.min_counts = 4;
    cfg->frozen.min_duty = MN_R(0.10);
    return mn_slip_config_default(&cfg->slip);
}

static void frozen_clear(mn_odometry_t *o)
{
    for (int i = 0; i < MN_WHEEL_COUNT; i++) {
        o->frozen_run[i] = 0;
    }
    o->frozen_mask = 0;
}

int mn__frozen_step(mn_odometry_t *o, uint8_t still_mask, int32_t residual_counts, uint8_t driven_mask)
{
    const mn_frozen_config_t *c = &o->cfg.frozen;
    if (c->updates == 0 || !o->row_residual.uniform) {
        return -1;
    }
    const uint8_t in_row = (uint8_t)(o->row_residual.pos_mask | o->row_residual.neg_mask);
    /* with d_k = 0 the residual's signed sum is the others' sum: -sign_k x the count delta they
     * imply for wheel k */
    const bool others_turn = residual_counts >= c->min_counts || residual_counts <= -(int32_t)c->min_counts;
    const uint8_t evidence = others_turn ? (uint8_t)(still_mask & driven_mask & in_row) : 0u;
    int best = -1;
    uint8_t best_run = 0;
    for (int k = 0; k < MN_WHEEL_COUNT; k++) {
        const uint8_t bit = (uint8_t)(1u << k);
        if (!(still_mask & bit)) {
            o->frozen_run[k] = 0; /* it counts: not frozen */
            o->frozen_mask = (uint8_t)(o->frozen_mask & ~bit);
            continue;
        }
        if ((evidence & bit) && o->frozen_run[k] < 255u) {
            /* (no evidence, e.g. the robot at rest: the run is kept, neither grown nor reset) */
            if (++o->frozen_run[k] >= c->updates) {
                o->frozen_mask |= bit;
            }
        }
        if ((o->frozen_mask & bit) && o->frozen_run[k] > best_run) {
            best = k;
            best_run = o->frozen_run[k];
        }
    }
    return best;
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
    if (!mn_is_finite(cfg->frozen.min_duty)) {
        return MN_ERR_NONFINITE;
    }
    if (cfg->frozen.min_counts < 1 || cfg->frozen.min_duty < 0 || cfg->frozen.min_duty > MN_R(1.0)) {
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
    make_rows(&o, kin);
    for (int i = 0; i < MN_WHEEL_COUNT; i++) {
        o.last_counts[i] = counts[i];
    }
    o.pose = *pose;
    o.pose.theta_rad = mn_wrap_angle(pose->theta_rad);
    o.heading_cs[0] = mn_cos(o.pose.theta_rad);
    o.heading_cs[1] = mn_sin(o.pose.theta_rad);
    o.renorm_count = 0;
    o.theta_comp = 0;
    o.k_dt_s = 0;
    o.k_radps_per_count = 0;
    frozen_clear(&o);
    o.frozen_min_q15 = (int16_t)(cfg->frozen.min_duty * MN_R(32767.0) + MN_R(0.5));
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
    odom->heading_cs[0] = mn_cos(odom->pose.theta_rad);
    odom->heading_cs[1] = mn_sin(odom->pose.theta_rad);
    odom->renorm_count = 0;
    odom->theta_comp = 0;
    frozen_clear(odom);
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

/* Heading wrap for a small step (no fmod in the usual case; compares on the bits). */
static mn_real_t wrap_step(mn_real_t a)
{
    if (!mn__lt(a, MN_PI)) {
        a -= 2 * MN_PI;
    } else if (mn__lt(a, -MN_PI)) {
        a += 2 * MN_PI;
    }
    if (!mn__lt(a, MN_PI) || mn__lt(a, -MN_PI)) {
        a = mn_wrap_angle(a);
    }
    return a;
}

/* Exact arc, no checks. Robot-frame displacement dx, dy over a heading change dth, from the pose
 * p whose heading has cosine/sine cs[0], cs[1]; cs is rotated by dth (no trig for small steps).
 * With a = sin(d)/d, b = (1 - cos d)/d and, as complex numbers, h = c + i s and
 * u = h (a + i b): the field-frame displacement is u (dx + i dy), and since
 * e^{i d} = 1 + i d (a + i b) the new heading is h e^{i d} = h + i d u
 * (docs/derivations/odometry.md): 14 multiplies with the series, no sin d, cos d needed. */
static MN__INLINE void integrate(mn_pose2d_t *p, mn_real_t cs[2], mn_real_t *theta_comp, mn_real_t dx, mn_real_t dy,
                      mn_real_t dth)
{
    mn_real_t a, b;
    if (mn__abs_key(dth) < mn__bits(MN_ODOM_SERIES_MAX_RAD)) {
        mn_real_t t = dth * dth;
#if MN_REAL_IS_FLOAT
        if (mn__bits(t) < mn__bits(MN_R(0.0025))) { /* |d| < 0.05 rad: the next terms are below float precision */
            a = MN_R(1.0) - t * (MN_R(1.0) / 6);
            b = dth * (MN_R(0.5) - t * (MN_R(1.0) / 24));
        } else {
            a = MN_R(1.0) - t * (MN_R(1.0) / 6 - t * (MN_R(1.0) / 120));
            b = dth * (MN_R(0.5) - t * (MN_R(1.0) / 24 - t * (MN_R(1.0) / 720)));
        }
#else
        a = 1.0 - t * (1.0 / 6 - t * (1.0 / 120 - t * (1.0 / 5040 - t * (1.0 / 362880))));
        b = dth * (0.5 - t * (1.0 / 24 - t * (1.0 / 720 - t * (1.0 / 40320 - t * (1.0 / 3628800)))));
#endif
    } else {
        a = mn_sin(dth) / dth;
        b = (MN_R(1.0) - mn_cos(dth)) / dth;
    }
    const mn_real_t c = cs[0], s = cs[1];
    const mn_real_t ux = c * a - s * b, uy = s * a + c * b;
    p->x_m += ux * dx - uy * dy;
    p->y_m += uy * dx + ux * dy;
    if (theta_comp != NULL) {
        /* compensated (Kahan) sum: in float, 10 min of 100 Hz steps would otherwise drift ~1e-3 rad */
        mn_real_t yk = dth - *theta_comp;
        mn_real_t tk = p->theta_rad + yk;
        *theta_comp = (tk - p->theta_rad) - yk;
        p->theta_rad = wrap_step(tk);
    } else {
        p->theta_rad = wrap_step(p->theta_rad + dth);
    }
    cs[0] = c - dth * uy;
    cs[1] = s + dth * ux;
}

/* Keep |(cos, sin)| = 1 against rounding: one Newton step of 1/sqrt (no division, no sqrt). */
static void renormalise(mn_real_t cs[2])
{
    mn_real_t k = MN_R(1.5) - MN_R(0.5) * (cs[0] * cs[0] + cs[1] * cs[1]);
    cs[0] *= k;
    cs[1] *= k;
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
    mn_real_t cs[2] = {mn_cos(p.theta_rad), mn_sin(p.theta_rad)};
    integrate(&p, cs, NULL, twist->vx_mps * dt_s, twist->vy_mps * dt_s, twist->omega_radps * dt_s);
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

/* Prepare a matrix row for count deltas (see mn_odom_row_t). */
static void make_row(mn_odom_row_t *rw, const mn_real_t *m)
{
    mn_real_t mag = 0;
    rw->uniform = true;
    rw->pos_mask = rw->neg_mask = 0;
    for (int i = 0; i < MN_WHEEL_COUNT; i++) {
        mn_real_t a = mn_fabs(m[i]);
        rw->sign[i] = m[i] > 0 ? 1 : (m[i] < 0 ? -1 : 0);
        if (m[i] > 0) {
            rw->pos_mask = (uint8_t)(rw->pos_mask | (1u << i));
        } else if (m[i] < 0) {
            rw->neg_mask = (uint8_t)(rw->neg_mask | (1u << i));
        }
        if (a != 0) {
            if (mag == 0) {
                mag = a;
            } else if (mn_fabs(a - mag) > MN_R(1e-6) * mag) {
                rw->uniform = false;
            }
        }
    }
    rw->mag = mag;
    rw->scale = 0;
}

static bool same_row(const mn_odom_row_t *a, const mn_odom_row_t *b)
{
    if (!a->uniform || !b->uniform || mn_fabs(a->mag - b->mag) > MN_R(1e-6) * a->mag) {
        return false;
    }
    for (int i = 0; i < MN_WHEEL_COUNT; i++) {
        if (a->sign[i] != b->sign[i]) {
            return false;
        }
    }
    return true;
}

static void make_rows(mn_odometry_t *o, const mn_kinematics_t *kin)
{
    make_row(&o->row_residual, kin->null_vec);
    for (int r = 0; r < 3; r++) {
        make_row(&o->row_fwd[r], kin->fwd[r]);
    }
    for (int k = 0; k < MN_WHEEL_COUNT; k++) {
        for (int r = 0; r < 3; r++) {
            make_row(&o->row_tri[k][r], kin->triplet[k][r]);
        }
        o->tri_omega_alias[k] = (uint8_t)k;
        for (int j = 0; j < k; j++) {
            if (same_row(&o->row_tri[k][2], &o->row_tri[j][2])) {
                o->tri_omega_alias[k] = (uint8_t)j;
                break;
            }
        }
    }
}

/* The rows' scale for the conversion k (rad/s of wheel per count) of a new dt. */
static void set_scale(mn_odometry_t *o, mn_real_t k)
{
    o->k_radps_per_count = k;
    o->row_residual.scale = o->row_residual.mag * k;
    for (int r = 0; r < 3; r++) {
        o->row_fwd[r].scale = o->row_fwd[r].mag * k;
    }
    for (int t = 0; t < MN_WHEEL_COUNT; t++) {
        for (int r = 0; r < 3; r++) {
            o->row_tri[t][r].scale = o->row_tri[t][r].mag * k;
        }
    }
}

/* m . w in reals (rows that are not uniform, or huge deltas). */
MN__NOINLINE static mn_real_t eval_row_real(const mn_real_t *m, const mn_real_t w[MN_WHEEL_COUNT])
{
    mn_real_t acc = 0;
    for (int i = 0; i < MN_WHEEL_COUNT; i++) {
        if (mn__abs_key(m[i]) != 0) {
            acc += m[i] * w[i];
        }
    }
    return acc;
}

/* row . w for count deltas d (|d| < 2^28 when small) or wheel speeds w: a uniform row is an
 * integer sum of +-d times its scale (one conversion, one multiply). Inlined (AVR: the call and
 * its register saves cost as much as the sum). */
static MN__INLINE mn_real_t eval_row(const mn_odom_row_t *rw, const mn_real_t *m, const int32_t d[MN_WHEEL_COUNT],
                                     bool small, const mn_real_t w[MN_WHEEL_COUNT])
{
    if (rw->uniform && small) {
        /* unrolled on the sign masks: bit tests, no loop counter (AVR) */
        const uint8_t pm = rw->pos_mask, nm = rw->neg_mask;
        int32_t acc = 0;
        if (pm & 1u) {
            acc += d[0];
        }
        if (nm & 1u) {
            acc -= d[0];
        }
        if (pm & 2u) {
            acc += d[1];
        }
        if (nm & 2u) {
            acc -= d[1];
        }
        if (pm & 4u) {
            acc += d[2];
        }
        if (nm & 4u) {
            acc -= d[2];
        }
        if (pm & 8u) {
            acc += d[3];
        }
        if (nm & 8u) {
            acc -= d[3];
        }
        return (mn_real_t)acc * rw->scale;
    }
    return eval_row_real(m, w);
}

static MN__INLINE bool all_finite4(const mn_real_t v[MN_WHEEL_COUNT])
{
    return mn_is_finite(v[0]) && mn_is_finite(v[1]) && mn_is_finite(v[2]) && mn_is_finite(v[3]);
}

/* Input checks on the floats' bits (integer compares): finite, 0 < dt <= max, |duty| <= 1. */
static mn_status_t check_input(const mn_odom_input_t *in, mn_real_t dt_s)
{
    if (!mn_is_finite(dt_s)) {
        return MN_ERR_NONFINITE;
    }
    if (!(mn__bits(dt_s) > 0) || mn__bits(dt_s) > mn__bits(MN_ODOM_MAX_DT_S)) {
        return MN_ERR_RANGE;
    }
    if (in->gyro_valid && !mn_is_finite(in->gyro_rate_radps)) {
        return MN_ERR_NONFINITE;
    }
    if (in->setpoint_valid && !all_finite4(in->setpoint_radps)) {
        return MN_ERR_NONFINITE;
    }
    if (in->motor_cmd_valid) {
        if (!all_finite4(in->motor_cmd)) {
            return MN_ERR_NONFINITE;
        }
        for (int i = 0; i < MN_WHEEL_COUNT; i++) {
            if (mn__abs_gt(in->motor_cmd[i], MN_R(1.0))) {
                return MN_ERR_RANGE;
            }
        }
    }
    return MN_OK;
}

/* MN_ODOM_SLIP_ID: the identifier's verdict into r; true when the translation is the
 * least-squares one (left to the caller). Out of line: its locals stay off the caller's frame. */
MN__NOINLINE static int slip_step(mn_odometry_t *odom, const mn_kinematics_t *kin, const mn_odom_input_t *in,
                                   mn_real_t dt_s, mn_odom_report_t *r)
{
    const mn__slip_in_t si = {r->wheel_radps,
                              in->setpoint_valid ? in->setpoint_radps : NULL,
                              in->motor_cmd_valid ? in->motor_cmd : NULL,
                              in->gyro_rate_radps,
                              true,
                              dt_s,
                              r->residual_radps,
                              r->triplet_omega_radps,
                              r->gyro_mismatch_radps};
    mn__slip_out_t v;
    const int how = mn__slip_id_decide(&odom->slip, kin, &si, true, &v);
    r->slip_mask = v.slip_mask;
    r->slip_wheel = v.slip_wheel;
    r->triplet_used = v.slip_wheel;
    r->evidence = v.evidence;
    if (how != MN__CHASSIS_LS) {
        r->chassis.vx_mps = v.chassis.vx_mps;
        r->chassis.vy_mps = v.chassis.vy_mps;
    }
    return how;
}

static mn_status_t update_checked(mn_odometry_t *odom, const mn_odom_input_t *in, mn_real_t dt_s,
                                  mn_odom_report_t *r);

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
    if (mn__bits(dt_s) != mn__bits(odom->k_dt_s)) {
        /* a new dt: one division, the rows' scales (the firmware's dt is constant) */
        mn_real_t inv_dt = MN_R(1.0) / dt_s;
        if (!mn_is_finite(inv_dt)) {
            return MN_ERR_RANGE; /* dt so small that 1/dt overflows */
        }
        set_scale(odom, odom->rad_per_count * inv_dt);
        odom->k_dt_s = dt_s;
    }
    if (report == NULL) {
        mn_odom_report_t local;
        return update_checked(odom, in, dt_s, &local);
    }
    return update_checked(odom, in, dt_s, report);
}

/* The update after its checks. From here on it cannot fail (dt_s is bounded, so finite inputs give
 * a finite pose): the report is written in place, the identifier's history updated in place. */
MN__NOINLINE static mn_status_t update_checked(mn_odometry_t *odom, const mn_odom_input_t *in, mn_real_t dt_s,
                                               mn_odom_report_t *r)
{
    const mn_kinematics_t *kin = odom->kin;
    const mn_real_t k = odom->k_radps_per_count;
    int32_t d[MN_WHEEL_COUNT];
    bool small = true;
    for (int i = 0; i < MN_WHEEL_COUNT; i++) {
        d[i] = count_delta(in->counts[i], odom->last_counts[i]);
        small = small && d[i] < (1L << 28) && d[i] > -(1L << 28);
        r->wheel_radps[i] = (mn_real_t)d[i] * k;
    }
    const bool gyro = in->gyro_valid;
    uint8_t mode = odom->cfg.mode;
    if (!gyro) {
        mode = MN_ODOM_WHEELS;
    }
    r->slip_mask = 0;
    r->slip_wheel = -1;
    r->triplet_used = -1;
    r->evidence = MN_SLIP_EV_NONE;
    r->mode_used = mode;
    r->gyro_used = false;

    /* Consistency figures (every mode reports them): residual and the triplets' rotations. */
    r->residual_radps = eval_row(&odom->row_residual, kin->null_vec, d, small, r->wheel_radps);
    int frozen = -1;
    if (odom->cfg.frozen.updates != 0) {
        uint8_t still = 0, driven = 0x0Fu;
        int32_t res = 0;
        for (int i = 0; i < MN_WHEEL_COUNT; i++) {
            still = (uint8_t)(still | (d[i] == 0 ? 1u << i : 0u));
            /* (deltas beyond 2^28 clamped: the sum stays in int32; it is only compared with a
             * few counts) */
            const int32_t di = d[i] > (1L << 28) ? (1L << 28) : (d[i] < -(1L << 28) ? -(1L << 28) : d[i]);
            res += odom->row_residual.sign[i] * di;
            if (in->motor_cmd_valid && mn_fabs(in->motor_cmd[i]) < odom->cfg.frozen.min_duty) {
                driven = (uint8_t)(driven & ~(1u << i));
            }
        }
        frozen = mn__frozen_step(odom, still, res, driven);
        if (frozen >= 0 && !(kin->triplet_mask & (1u << frozen))) {
            frozen = -1; /* no triplet without it: reported, not left out */
        }
    }
    r->frozen_mask = odom->frozen_mask;
    for (int t = 0; t < MN_WHEEL_COUNT; t++) {
        const int a = odom->tri_omega_alias[t];
        mn_real_t om = 0;
        if (a != t) {
            r->triplet_omega_radps[t] = r->triplet_omega_radps[a];
            r->gyro_mismatch_radps[t] = r->gyro_mismatch_radps[a];
            continue;
        }
        if (kin->triplet_mask & (1u << t)) {
            om = eval_row(&odom->row_tri[t][2], kin->triplet[t][2], d, small, r->wheel_radps);
        }
        r->triplet_omega_radps[t] = om;
        r->gyro_mismatch_radps[t] = gyro ? om - in->gyro_rate_radps : 0;
    }

    int how = MN__CHASSIS_LS;
    if (mode == MN_ODOM_SLIP_ID) {
        if (!mn__slip_id_quiet(&odom->slip, r->gyro_mismatch_radps)) {
            how = slip_step(odom, kin, in, dt_s, r);
        }
    } else if (mode == MN_ODOM_PAPER_TRIPLET) {
        /* Paper III.A: the triplet whose R w is closest to R w_gyro; scan in the paper's order
         * (9)..(12), i.e. excluding V1..V4; a later triplet wins only if strictly closer. */
        int best = -1;
        mn_real_t beat = 0; /* a later triplet must come below this: best |mismatch| - tie */
        for (int n = 0; n < MN_WHEEL_COUNT; n++) {
            int ex = mn_paper_wheel_map[n].wheel;
            if (!(kin->triplet_mask & (1u << ex))) {
                continue;
            }
            mn_real_t m = mn_fabs(r->gyro_mismatch_radps[ex]);
            if (best < 0 || mn__lt(m, beat)) {
                best = ex;
                beat = m - MN_ODOM_TIE_RADPS;
            }
        }
        if (best >= 0) {
            r->chassis.vx_mps = eval_row(&odom->row_tri[best][0], kin->triplet[best][0], d, small, r->wheel_radps);
            r->chassis.vy_mps = eval_row(&odom->row_tri[best][1], kin->triplet[best][1], d, small, r->wheel_radps);
            r->triplet_used = (int8_t)best;
            how = MN__CHASSIS_FULL;
            if (mn__abs_gt(r->residual_radps, odom->cfg.slip.residual_threshold_radps)) {
                r->slip_wheel = (int8_t)best;
                r->slip_mask = (uint8_t)(1u << best);
            }
        }
    }
    if (frozen >= 0) {
        /* a frozen encoder: the triplet without it, whatever the mode decided */
        r->chassis.vx_mps = eval_row(&odom->row_tri[frozen][0], kin->triplet[frozen][0], d, small, r->wheel_radps);
        r->chassis.vy_mps = eval_row(&odom->row_tri[frozen][1], kin->triplet[frozen][1], d, small, r->wheel_radps);
        r->triplet_used = (int8_t)frozen;
        r->slip_mask = (uint8_t)(r->slip_mask | odom->frozen_mask);
        r->slip_wheel = (int8_t)frozen;
        how = MN__CHASSIS_FULL;
    }
    if (how != MN__CHASSIS_FULL) {
        mn_real_t vx = eval_row(&odom->row_fwd[0], kin->fwd[0], d, small, r->wheel_radps);
        mn_real_t vy = eval_row(&odom->row_fwd[1], kin->fwd[1], d, small, r->wheel_radps);
        if (how == MN__CHASSIS_LS_PLUS) {
            vx += r->chassis.vx_mps;
            vy += r->chassis.vy_mps;
        }
        r->chassis.vx_mps = vx;
        r->chassis.vy_mps = vy;
    }
    if (mode == MN_ODOM_WHEELS && frozen >= 0) {
        r->chassis.omega_radps = r->triplet_omega_radps[frozen];
    } else if (mode == MN_ODOM_WHEELS) {
        r->chassis.omega_radps = eval_row(&odom->row_fwd[2], kin->fwd[2], d, small, r->wheel_radps);
    } else {
        r->chassis.omega_radps = in->gyro_rate_radps;
        r->gyro_used = true;
    }

    mn_pose2d_t p = odom->pose;
    mn_real_t cs[2] = {odom->heading_cs[0], odom->heading_cs[1]};
    mn_real_t comp = odom->theta_comp;
    integrate(&p, cs, &comp, r->chassis.vx_mps * dt_s, r->chassis.vy_mps * dt_s, r->chassis.omega_radps * dt_s);
    if (!mn_is_finite(p.x_m) || !mn_is_finite(p.y_m)) {
        /* not reachable with checked inputs short of |x| near the float range; the pose is kept
         * (the report and the identifier's history hold this update's figures) */
        return MN_ERR_NONFINITE;
    }
    if (++odom->renorm_count >= 16) {
        odom->renorm_count = 0;
        renormalise(cs);
    }
    /* Commit. */
    odom->pose = p;
    odom->heading_cs[0] = cs[0];
    odom->heading_cs[1] = cs[1];
    odom->theta_comp = comp;
    odom->last_counts[0] = in->counts[0]; /* unrolled: cheaper than a loop or memcpy on the AVR */
    odom->last_counts[1] = in->counts[1];
    odom->last_counts[2] = in->counts[2];
    odom->last_counts[3] = in->counts[3];
    return MN_OK;
}
