/*
 * odometry_q.c - fixed-point twin of the odometry (see mecanav/odometry_q.h and
 * docs/derivations/odometry_q.md).
 *
 * Per update (common path, integers only):
 *   d_i     = counts_i - last_i                                  (|d_i| <= max_delta_counts)
 *   S_row   = sum of +-d_i over the row's non-zero entries        (int16: 4 * 8191 < 2^15)
 *   value   = S_row * K_row, K = hi + lo / 2^16 fixed at init; the low 16 bits of the product
 *             are carried (remainder) where the value is integrated, so sums do not drift
 *   heading = theta_bam += gyro * K_gyro (or S_omega * K_omega), remainder in 2^-16 bam
 *   arc     = exact arc for a constant twist: field step = R(theta) [a -b; b a] (dx, dy),
 *             a = sin(d)/d, b = (1 - cos d)/d from their series in Q16, R(theta) from the carried
 *             Q14 cos/sin; the step is integrated in 2^-30 m with its remainder carried
 * Slip ticks of MN_ODOM_SLIP_ID (the pair test fails): mn__slip_id_decide on float figures.
 * The integer primitives (products, halves, rounding shifts) are mn_fixed.h's.
 */
#include "mecanav/odometry_q.h"

#include "mn_fixed.h"
#include "mn_math.h"
#include "odom_common.h"

/* 0.5 rad as a binary angle: the largest heading step per update (arc series, formats). */
#define MN_ODOMQ_MAX_STEP_BAM INT32_C(341782637)
/* Largest robot-frame displacement per update, 2^-16 m (0.2 m): keeps the Q30 step in int32. */
#define MN_ODOMQ_MAX_DISP_Q16 INT32_C(13107)
/* |x|, |y| limit before an update, 2^-16 m (32766 m): one update moves less than 1 m. */
#define MN_ODOMQ_MAX_POS_Q16 (INT32_C(32766) * 65536)

/* floor((v * K * 2^16 + *rem) / 2^16) for |v| < 2^15; *rem := the low 16 bits. */
static MN__INLINE int32_t mul_k(int16_t v, mn_odomq_scale_t k, uint16_t *rem)
{
    int32_t low = mn__mul_us(k.lo, v) + (int32_t)*rem; /* |.| < 2^31 */
    *rem = (uint16_t)(uint32_t)low;
    return mn__mul_ss(v, k.hi) + mn__shr16_floor(low);
}

/* floor((v + *rem8) / 2^8), *rem8 := the low 8 bits (2^-24 m -> 2^-16 m with the remainder kept). */
static MN__INLINE int32_t q24_to_q16(int32_t v, uint8_t *rem8)
{
    const uint32_t t = (uint32_t)v + *rem8 + UINT32_C(0x80000000);
    *rem8 = (uint8_t)t;
    return (int32_t)(t >> 8) - INT32_C(0x800000);
}

/* The same for a 32-bit v (the gyro, |v| < 2^30, |result| < 2^31): v = vh 2^16 + vl,
 * v K 2^16 = vh hi 2^32 + (vl hi + vh lo) 2^16 + vl lo; the sum is formed modulo 2^32 (the
 * partial sums may exceed int32, the result does not) and reinterpreted. */
static MN__INLINE int32_t mul_k32(int32_t v, mn_odomq_scale_t k, uint16_t *rem)
{
    const int16_t vh = mn__hi16_floor(v);
    const uint16_t vl = (uint16_t)(uint32_t)v;
    const uint32_t low = mn__mul_uu(vl, k.lo) + *rem; /* < 2^32 - 2^16 */
    *rem = (uint16_t)low;
    const uint32_t acc = ((uint32_t)mn__mul_ss(vh, k.hi) << 16) + (uint32_t)mn__mul_us(vl, k.hi) +
                         (uint32_t)mn__mul_us(k.lo, vh) + (low >> 16);
    return mn__s32_from_bits(acc);
}

/* Signed sum of the deltas over a uniform row given by its sign masks (unrolled, as odometry.c). */
static MN__INLINE int16_t row_sum(uint8_t pm, uint8_t nm, const int16_t d[MN_WHEEL_COUNT])
{
    int16_t acc = 0;
    if (pm & 1u) {
        acc = (int16_t)(acc + d[0]);
    }
    if (nm & 1u) {
        acc = (int16_t)(acc - d[0]);
    }
    if (pm & 2u) {
        acc = (int16_t)(acc + d[1]);
    }
    if (nm & 2u) {
        acc = (int16_t)(acc - d[1]);
    }
    if (pm & 4u) {
        acc = (int16_t)(acc + d[2]);
    }
    if (nm & 4u) {
        acc = (int16_t)(acc - d[2]);
    }
    if (pm & 8u) {
        acc = (int16_t)(acc + d[3]);
    }
    if (nm & 8u) {
        acc = (int16_t)(acc - d[3]);
    }
    return acc;
}

static int row_entries(const mn_odom_row_t *rw)
{
    int n = 0;
    for (int i = 0; i < MN_WHEEL_COUNT; i++) {
        n += rw->sign[i] != 0;
    }
    return n;
}

/* K (>= 0, finite) as hi + lo / 2^16; false when it does not fit. */
static bool make_scale(mn_real_t k, mn_odomq_scale_t *s)
{
    if (!mn_is_finite(k) || !(k >= 0) || !(k < MN_R(32767.0))) {
        return false;
    }
    const mn_real_t v = k * MN_R(65536.0) + MN_R(0.5);
    const uint32_t u = (uint32_t)v;
    s->hi = (int16_t)(u >> 16);
    s->lo = (uint16_t)u;
    return true;
}

/* The largest per-wheel delta D with n * D * K <= lim for a scale K (real value k). */
static int32_t delta_limit(mn_real_t k, int n, mn_real_t lim)
{
    if (n == 0 || !(k > 0)) {
        return MN_ODOMQ_MAX_DELTA_COUNTS;
    }
    const mn_real_t dmax = lim / (k * (mn_real_t)n);
    if (!(dmax < (mn_real_t)MN_ODOMQ_MAX_DELTA_COUNTS)) {
        return MN_ODOMQ_MAX_DELTA_COUNTS;
    }
    return (int32_t)dmax;
}

static int32_t limit_i32(mn_real_t v)
{
    if (!(v < MN_R(2147483000.0))) {
        return INT32_MAX;
    }
    return v > 0 ? (int32_t)v : 0;
}

/* Prepare the scales and limits into q (q->f already initialised). */
static mn_status_t make_scales(mn_odomq_t *q, mn_real_t dt_s)
{
    const mn_odometry_t *f = &q->f;
    const mn_kinematics_t *kin = f->kin;
    const mn_real_t rpc = f->rad_per_count;
    const mn_real_t bam_per_rad = MN_R(4294967296.0) / (2 * MN_PI);
    const mn_real_t lim_disp = (mn_real_t)MN_ODOMQ_MAX_DISP_Q16 * MN_R(256.0), lim_step = (mn_real_t)MN_ODOMQ_MAX_STEP_BAM;
    int32_t dmax = MN_ODOMQ_MAX_DELTA_COUNTS;
    int32_t l;

    if (!f->row_residual.uniform || !f->row_fwd[0].uniform || !f->row_fwd[1].uniform || !f->row_fwd[2].uniform) {
        return MN_ERR_RANGE;
    }
    const mn_odom_row_t *rows[4] = {&f->row_residual, &f->row_fwd[0], &f->row_fwd[1], &f->row_fwd[2]};
    for (int r = 0; r < 4; r++) {
        q->row_pm[r] = rows[r]->pos_mask;
        q->row_nm[r] = rows[r]->neg_mask;
    }
    const mn_slip_id_t *sid = &f->slip;
    if (!(sid->pairwise && sid->pair_ls && sid->pair_tri[0] >= 0 && sid->pair_tri[1] >= 0)) {
        return MN_ERR_RANGE;
    }
    for (int r = 0; r < 2; r++) {
        const mn_real_t k = f->row_fwd[r].mag * rpc * MN_R(16777216.0);
        if (!make_scale(k, &q->k_fwd[r])) {
            return MN_ERR_RANGE;
        }
        l = delta_limit(k, row_entries(&f->row_fwd[r]), lim_disp);
        dmax = l < dmax ? l : dmax;
    }
    {
        const mn_real_t k = f->row_fwd[2].mag * rpc * bam_per_rad;
        if (!make_scale(k, &q->k_omega)) {
            return MN_ERR_RANGE;
        }
        l = delta_limit(k, row_entries(&f->row_fwd[2]), lim_step);
        dmax = l < dmax ? l : dmax;
    }
    q->tri_count = 0;
    for (int t = 0; t < MN_WHEEL_COUNT; t++) {
        q->k_tri[t][0].hi = q->k_tri[t][1].hi = 0;
        q->k_tri[t][0].lo = q->k_tri[t][1].lo = 0;
        q->row_pm[MN_ODOMQ_ROW_TRI + 3 * t] = q->row_nm[MN_ODOMQ_ROW_TRI + 3 * t] = 0;
        q->row_pm[MN_ODOMQ_ROW_TRI + 3 * t + 1] = q->row_nm[MN_ODOMQ_ROW_TRI + 3 * t + 1] = 0;
        q->row_pm[MN_ODOMQ_ROW_TRI + 3 * t + 2] = q->row_nm[MN_ODOMQ_ROW_TRI + 3 * t + 2] = 0;
        q->tri_of[t] = 0xFF;
        if (!(kin->triplet_mask & (1u << t))) {
            continue;
        }
        for (int r = 0; r < 3; r++) {
            const mn_odom_row_t *rw = &f->row_tri[t][r];
            mn_odomq_scale_t sc;
            if (!rw->uniform) {
                return MN_ERR_RANGE;
            }
            const mn_real_t k = rw->mag * rpc * (r < 2 ? MN_R(16777216.0) : bam_per_rad);
            if (!make_scale(k, &sc)) {
                return MN_ERR_RANGE;
            }
            q->row_pm[MN_ODOMQ_ROW_TRI + 3 * t + r] = rw->pos_mask;
            q->row_nm[MN_ODOMQ_ROW_TRI + 3 * t + r] = rw->neg_mask;
            if (r < 2) {
                q->k_tri[t][r] = sc;
                l = delta_limit(k, row_entries(rw), lim_disp);
                dmax = l < dmax ? l : dmax;
            } else if (f->tri_omega_alias[t] != t && q->tri_of[f->tri_omega_alias[t]] != 0xFF) {
                q->tri_of[t] = q->tri_of[f->tri_omega_alias[t]]; /* the same rotation row */
            } else {
                const uint8_t j = q->tri_count++;
                q->tri_of[t] = j;
                q->tri_row_pm[j] = rw->pos_mask;
                q->tri_row_nm[j] = rw->neg_mask;
                q->k_tri_row[j] = sc;
            }
        }
    }
    if (dmax < 64) {
        return MN_ERR_RANGE;
    }
    q->max_delta_counts = (int16_t)dmax;
    if (!make_scale(dt_s * MN_R(65536.0) / (2 * MN_PI), &q->k_gyro)) {
        return MN_ERR_RANGE;
    }
    l = limit_i32(MN_R(0.5) / dt_s * MN_R(65536.0));
    q->max_gyro_q16radps = l < (INT32_C(1) << 30) ? l : (INT32_C(1) << 30);

    /* thresholds: |S_r| * |n| rpc / dt > thr  <=>  |S_r| > floor(thr / (|n| rpc / dt)) */
    q->radps_per_count = rpc / dt_s;
    q->residual_radps_per_count = f->row_residual.mag * q->radps_per_count;
    l = limit_i32(f->cfg.slip.residual_threshold_radps / q->residual_radps_per_count);
    q->residual_limit_counts = (int16_t)(l < 32767 ? l : 32767);
    /* |c_p mismatch| > thr  <=>  |mismatch_bam| > thr / |c_p| dt bam_per_rad */
    q->radps_per_bam = MN_R(1.0) / (bam_per_rad * dt_s);
    for (int p = 0; p < 2; p++) {
        const mn_real_t c = mn_fabs(sid->pair_c[p]);
        q->pair_limit_bam[p] = c > 0 ? limit_i32(sid->cfg.pair_threshold_radps / c * dt_s * bam_per_rad) : INT32_MAX;
    }
    q->pair_tri[0] = (uint8_t)sid->pair_tri[0];
    q->pair_tri[1] = (uint8_t)sid->pair_tri[1];
    q->q16m_per_mps = dt_s * MN_R(65536.0);
    /* the integer pairwise decision (slip_tick_q) */
    q->slipq = !(sid->cfg.load_accel_mps2 > 0);
    for (int p = 0; p < 2; p++) {
        q->pair_sd[p] = (int8_t)(sid->pair_c[p] > 0 ? 1 : (sid->pair_c[p] < 0 ? -1 : 0));
        q->pair_si[p] = (int8_t)(sid->pair_inv_lambda[p] > 0 ? 1 : -1);
        q->pair_kd[p] = sid->pair_c[p] * q->radps_per_bam;
        q->slipq = q->slipq && q->pair_sd[p] != 0;
    }
    {
        /* least-squares corrections per bam of mismatch, in 2^-32 m (2^-16 m times 2^16) */
        mn_real_t kmax = 0;
        for (int p = 0; p < 2; p++) {
            for (int r = 0; r < 2; r++) {
                const mn_real_t a = mn_fabs(sid->pair_q[p][r] * q->pair_kd[p] * q->q16m_per_mps);
                kmax = a > kmax ? a : kmax;
            }
        }
        const uint8_t sh = 16; /* 2^-32 m per bam; < 4 with the mismatch clamped to 2^29 */
        q->slipq = q->slipq && kmax * MN_R(65536.0) < MN_R(4.0);
        for (int p = 0; p < 2; p++) {
            for (int r = 0; r < 2; r++) {
                const mn_real_t kc = sid->pair_q[p][r] * q->pair_kd[p] * q->q16m_per_mps * (mn_real_t)(INT32_C(1) << sh);
                q->pair_kc_sgn[p][r] = (int8_t)(kc < 0 ? -1 : 1);
                q->slipq = make_scale(mn_fabs(kc), &q->pair_kc[p][r]) && q->slipq;
            }
        }
    }
    {
        /* |slip| per bam of mismatch of the wheel named in pair p (slip_abs): |kd_p| for wheel j,
         * |kd_p / lambda_p| for wheel i unless the pair is unit; their ratios pair 0 / pair 1 */
        mn_real_t per_bam[2][2];
        for (int p = 0; p < 2; p++) {
            const mn_real_t kd = mn_fabs(q->pair_kd[p]);
            per_bam[p][0] = sid->pair_unit[p] ? kd : kd * mn_fabs(sid->pair_inv_lambda[p]);
            per_bam[p][1] = kd;
        }
        q->slip_ratio_q = true;
        for (int a = 0; a < 2; a++) {
            for (int b = 0; b < 2; b++) {
                const mn_real_t r = per_bam[1][b] > 0 ? per_bam[0][a] / per_bam[1][b] : MN_R(-1.0);
                q->slip_ratio_q = r < MN_R(3.9) && make_scale(r, &q->slip_ratio[a][b]) && q->slip_ratio_q;
            }
        }
    }
    {
        /* Q15 per count (below 32767: |counts| <= 8191 keeps counts x scale inside int32) */
        const mn_real_t v = q->radps_per_count * sid->inv_free_speed * MN_R(32768.0);
        q->slipq = make_scale(v, &q->torque_kq) && q->slipq;
        const mn_real_t db = sid->cfg.torque_deadband * MN_R(32768.0);
        q->slipq = q->slipq && db < MN_R(32767.0);
        q->deadband_q15 = (int16_t)(db < MN_R(32767.0) ? db + MN_R(0.5) : 0);
    }
    q->dt_s = dt_s;
    q->mode = f->cfg.mode;
    return MN_OK;
}

static void set_pose(mn_odomq_t *q, const mn_qpose_t *p, const int32_t counts[MN_WHEEL_COUNT])
{
    for (int i = 0; i < MN_WHEEL_COUNT; i++) {
        q->last_counts[i] = counts[i];
    }
    q->pose = *p;
    q->theta_rem = 0;
    q->x_frac = q->y_frac = 0;
    q->dx_rem = q->dy_rem = 0;
    q->dx_rem8 = q->dy_rem8 = 0;
}

mn_status_t mn_odomq_init(mn_odomq_t *q, const mn_kinematics_t *kin, const mn_odom_config_t *cfg,
                          const int32_t counts[MN_WHEEL_COUNT], const mn_pose2d_t *pose, mn_real_t dt_s)
{
    if (q == NULL || kin == NULL || cfg == NULL || counts == NULL || pose == NULL) {
        return MN_ERR_NULL;
    }
    if (!mn_is_finite(dt_s)) {
        return MN_ERR_NONFINITE;
    }
    if (!(dt_s > 0) || !(dt_s <= MN_R(3.0))) {
        return MN_ERR_RANGE;
    }
    mn_odomq_t o;
    mn_status_t st = mn_odom_init(&o.f, kin, cfg, counts, pose);
    if (st != MN_OK) {
        return st;
    }
    mn_qpose_t qp;
    st = mn_qpose_from_pose(pose, &qp);
    if (st != MN_OK) {
        return st;
    }
    if (qp.x_q16m > MN_ODOMQ_MAX_POS_Q16 || qp.x_q16m < -MN_ODOMQ_MAX_POS_Q16 || qp.y_q16m > MN_ODOMQ_MAX_POS_Q16 ||
        qp.y_q16m < -MN_ODOMQ_MAX_POS_Q16) {
        return MN_ERR_RANGE;
    }
    st = make_scales(&o, dt_s);
    if (st != MN_OK) {
        return st;
    }
    set_pose(&o, &qp, counts);
    o.initialised = true;
    *q = o;
    return MN_OK;
}

mn_status_t mn_odomq_reset(mn_odomq_t *q, const int32_t counts[MN_WHEEL_COUNT], const mn_pose2d_t *pose)
{
    if (q == NULL || counts == NULL || pose == NULL) {
        return MN_ERR_NULL;
    }
    if (!q->initialised) {
        return MN_ERR_STATE;
    }
    mn_qpose_t qp;
    mn_status_t st = mn_qpose_from_pose(pose, &qp);
    if (st != MN_OK) {
        return st;
    }
    if (qp.x_q16m > MN_ODOMQ_MAX_POS_Q16 || qp.x_q16m < -MN_ODOMQ_MAX_POS_Q16 || qp.y_q16m > MN_ODOMQ_MAX_POS_Q16 ||
        qp.y_q16m < -MN_ODOMQ_MAX_POS_Q16) {
        return MN_ERR_RANGE;
    }
    st = mn_odom_reset(&q->f, counts, pose);
    if (st != MN_OK) {
        return st;
    }
    set_pose(q, &qp, counts);
    return MN_OK;
}

mn_status_t mn_odomq_set_mode(mn_odomq_t *q, mn_odom_mode_t mode)
{
    if (q == NULL) {
        return MN_ERR_NULL;
    }
    if (!q->initialised) {
        return MN_ERR_STATE;
    }
    const mn_status_t st = mn_odom_set_mode(&q->f, mode);
    if (st == MN_OK) {
        q->mode = (uint8_t)mode;
    }
    return st;
}

mn_status_t mn_odomq_get_pose(const mn_odomq_t *q, mn_pose2d_t *pose)
{
    if (q == NULL || pose == NULL) {
        return MN_ERR_NULL;
    }
    if (!q->initialised) {
        return MN_ERR_STATE;
    }
    return mn_qpose_to_pose(&q->pose, pose);
}

mn_status_t mn_odomq_get_qpose(const mn_odomq_t *q, mn_qpose_t *qpose)
{
    if (q == NULL || qpose == NULL) {
        return MN_ERR_NULL;
    }
    if (!q->initialised) {
        return MN_ERR_STATE;
    }
    *qpose = q->pose;
    return MN_OK;
}

mn_status_t mn_odomq_report_to_float(const mn_odomq_t *q, const mn_odomq_report_t *rep, mn_odom_report_t *out)
{
    if (q == NULL || rep == NULL || out == NULL) {
        return MN_ERR_NULL;
    }
    if (!q->initialised) {
        return MN_ERR_STATE;
    }
    for (int i = 0; i < MN_WHEEL_COUNT; i++) {
        out->wheel_radps[i] = (mn_real_t)rep->delta_counts[i] * q->radps_per_count;
        out->triplet_omega_radps[i] = (mn_real_t)rep->triplet_dtheta_bam[i] * q->radps_per_bam;
        out->gyro_mismatch_radps[i] = (mn_real_t)rep->gyro_mismatch_bam[i] * q->radps_per_bam;
    }
    out->residual_radps = (mn_real_t)rep->residual_counts * q->residual_radps_per_count;
    out->slip_mask = rep->slip_mask;
    out->slip_wheel = rep->slip_wheel;
    out->triplet_used = rep->triplet_used;
    out->evidence = rep->evidence;
    out->mode_used = rep->mode_used;
    out->gyro_used = rep->gyro_used;
    out->chassis.vx_mps = (mn_real_t)rep->dx_q16m / q->q16m_per_mps;
    out->chassis.vy_mps = (mn_real_t)rep->dy_q16m / q->q16m_per_mps;
    out->chassis.omega_radps = (mn_real_t)rep->dtheta_bam * q->radps_per_bam;
    return MN_OK;
}

/* Float value of the nearest integer, saturated to int16 (slip-tick corrections). */
static int16_t round_sat16(mn_real_t v)
{
    if (!(v < MN_R(32767.0))) {
        return 32767;
    }
    if (!(v > MN_R(-32767.0))) {
        return -32767;
    }
    return (int16_t)(v >= 0 ? (int32_t)(v + MN_R(0.5)) : -(int32_t)(MN_R(0.5) - v));
}

/* What a slip tick hands back. */
typedef struct slip_res {
    int how;
    int16_t cx, cy; /* correction (MN__CHASSIS_LS_PLUS) or translation (_FULL), 2^-16 m */
} slip_res_t;

/* A slip tick of MN_ODOM_SLIP_ID: the float identifier on float figures from the integer sums. Out of
 * line: its float frame stays off the common path. */
MN__NOINLINE static void slip_tick(mn_odomq_t *q, const mn_odomq_input_t *in, const int16_t d[MN_WHEEL_COUNT],
                                   int16_t s_res, const int32_t tri[MN_WHEEL_COUNT],
                                   const int32_t mis[MN_WHEEL_COUNT], mn_odomq_report_t *r, slip_res_t *res)
{
    mn_real_t w[MN_WHEEL_COUNT], om[MN_WHEEL_COUNT], mm[MN_WHEEL_COUNT], sp[MN_WHEEL_COUNT], cmd[MN_WHEEL_COUNT];
    const uint8_t *alias = q->f.tri_omega_alias;
    for (int i = 0; i < MN_WHEEL_COUNT; i++) {
        w[i] = (mn_real_t)d[i] * q->radps_per_count;
        sp[i] = mn_q_to_real(in->setpoint_q16radps[i], 16);
        cmd[i] = mn_q_to_real(in->motor_cmd_q15[i], 15);
        if (alias[i] != i) {
            om[i] = om[alias[i]];
            mm[i] = mm[alias[i]];
        } else {
            om[i] = (mn_real_t)tri[i] * q->radps_per_bam;
            mm[i] = (mn_real_t)mis[i] * q->radps_per_bam;
        }
    }
    const mn__slip_in_t si = {w,
                              in->setpoint_valid ? sp : NULL,
                              in->motor_cmd_valid ? cmd : NULL,
                              mn_q_to_real(in->gyro_q16radps, 16),
                              true,
                              q->dt_s,
                              (mn_real_t)s_res * q->residual_radps_per_count,
                              om,
                              mm};
    mn__slip_out_t v;
    res->how = mn__slip_id_decide(&q->f.slip, q->f.kin, &si, true, &v);
    r->slip_mask = v.slip_mask;
    r->slip_wheel = v.slip_wheel;
    r->triplet_used = v.slip_wheel;
    r->evidence = v.evidence;
    res->cx = res->cy = 0;
    if (res->how != MN__CHASSIS_LS) {
        res->cx = round_sat16(v.chassis.vx_mps * q->q16m_per_mps);
        res->cy = round_sat16(v.chassis.vy_mps * q->q16m_per_mps);
    }
}

/* Sign of wheel i's drive torque (slip_id.c torque_sign) and its magnitude, Q15 of duty. */
static MN__INLINE int torque_q15(const mn_odomq_t *q, const mn_odomq_input_t *in, const int16_t d[MN_WHEEL_COUNT], int i,
                                 int32_t *mag)
{
    uint16_t z = 0;
    const int32_t wq = mul_k(d[i], q->torque_kq, &z); /* w / w_free, Q15 (floor) */
    const int32_t t = (int32_t)in->motor_cmd_q15[i] - wq;
    *mag = (int32_t)mn__uabs32(t);
    if (*mag <= q->deadband_q15) {
        return 0;
    }
    return t > 0 ? 1 : -1;
}

/* decide_pair of slip_id.c without the load cue (slipq requires it off): the slips under each
 * hypothesis have signs sga (wheel a = i slips) and sgb (b = j); their magnitudes are read only by
 * the tracking cue, from the float mismatch (slip_id.c: si = -d / lambda, sj = d). */
static MN__INLINE int decide_pair_q(const mn_odomq_t *q, const mn_odomq_input_t *in, const int16_t d[MN_WHEEL_COUNT],
                                    int p, int sga, int sgb, int32_t mis, uint8_t *evidence)
{
    const mn_slip_id_t *sid = &q->f.slip;
    const int a = sid->pair[p][0], b = sid->pair[p][1];
    if (in->motor_cmd_valid) {
        int32_t ta, tb;
        const int ga = sga * torque_q15(q, in, d, a, &ta), gb = sgb * torque_q15(q, in, d, b, &tb);
        if (ga != gb) {
            *evidence = MN_SLIP_EV_TORQUE | MN__STRONG;
            return ga > gb ? a : b;
        }
        if (ga > 0) {
            /* both in their torque's sense: the harder-pushed wheel if clearly harder (ratio 1.5) */
            if (2 * ta > 3 * tb || 2 * tb > 3 * ta) {
                *evidence = MN_SLIP_EV_TORQUE_MAG | MN__STRONG;
                return ta >= tb ? a : b;
            }
            return mn__slip_pair_history(sid, p, evidence);
        }
    }
    if (!in->setpoint_valid) {
        return mn__slip_pair_history(sid, p, evidence);
    }
    /* tracking (slip_id.c, in float as there): errors of the candidates, their squared slips */
    const mn_real_t e[2] = {(mn_real_t)d[a] * q->radps_per_count - mn_q_to_real(in->setpoint_q16radps[a], 16),
                            (mn_real_t)d[b] * q->radps_per_count - mn_q_to_real(in->setpoint_q16radps[b], 16)};
    const mn_real_t dd = q->pair_kd[p] * (mn_real_t)mis;
    const mn_real_t sa = sid->pair_unit[p] ? dd : dd * sid->pair_inv_lambda[p];
    const mn_real_t s2[2] = {sa * sa, dd * dd};
    return mn__slip_pair_tracking(sid, p, e, s2, evidence);
}

/* |slip| of the wheel named in pair p (slip_id.c: si = -d / lambda for wheel i, sj = d), 0 for
 * none; floats only when both pairs name a wheel. */
static mn_real_t slip_abs(const mn_odomq_t *q, int p, int named, const int32_t mis[MN_WHEEL_COUNT])
{
    if (named < 0) {
        return 0;
    }
    const mn_slip_id_t *sid = &q->f.slip;
    const mn_real_t dd = mn_fabs(q->pair_kd[p] * (mn_real_t)mis[q->pair_tri[p]]);
    return named == sid->pair[p][0] && !sid->pair_unit[p] ? dd * mn_fabs(sid->pair_inv_lambda[p]) : dd;
}

/* Both pairs named a wheel: is pair 1's slip the larger (slip_abs(1) > slip_abs(0))? In integers,
 * |m1| > |m0| R (R to 2^-16, the mismatches below 2^29 bam), else in float as slip_id.c. */
MN__NOINLINE static bool pair1_slips_more(const mn_odomq_t *q, const int8_t named_p[2], const int32_t mis[MN_WHEEL_COUNT])
{
    const int32_t m0 = mis[q->pair_tri[0]], m1 = mis[q->pair_tri[1]];
    const uint32_t u0 = mn__uabs32(m0), u1 = mn__uabs32(m1);
    const uint32_t lim = UINT32_C(1) << 29;
    if (q->slip_ratio_q && u0 < lim && u1 < lim) {
        const mn_slip_id_t *sid = &q->f.slip;
        const uint8_t a = named_p[0] == sid->pair[0][0] ? 0u : 1u, b = named_p[1] == sid->pair[1][0] ? 0u : 1u;
        uint16_t rem = 0;
        /* an integer exceeds a real iff it exceeds its floor: floor(|m0| R) < 3.9 2^29 */
        return (int32_t)u1 > mul_k32((int32_t)u0, q->slip_ratio[a][b], &rem);
    }
    return slip_abs(q, 1, named_p[1], mis) > slip_abs(q, 0, named_p[0], mis);
}

/* Pair p of a slip tick (slip_tick_q; inlined with a constant p, so every q->pair_*[p] is a
 * constant offset): its decision when over its threshold, the report's wheel and evidence, its
 * history. */
static MN__INLINE void slip_pair_q(mn_odomq_t *q, const mn_odomq_input_t *in, const int16_t d[MN_WHEEL_COUNT],
                                   const int32_t mis[MN_WHEEL_COUNT], mn_odomq_report_t *r, int8_t named_p[2], int p)
{
    const int32_t m = mis[q->pair_tri[p]];
    int named = -1, strong = 0;
    uint8_t ev = MN_SLIP_EV_NONE;
    if (mn__uabs32(m) > (uint32_t)q->pair_limit_bam[p]) {
        const int sgd = m > 0 ? q->pair_sd[p] : -q->pair_sd[p]; /* sign of d; d != 0 here */
        named = decide_pair_q(q, in, d, p, -sgd * q->pair_si[p], sgd, m, &ev);
        strong = (ev & MN__STRONG) != 0;
        ev = (uint8_t)(ev & ~MN__STRONG);
    }
    named_p[p] = (int8_t)named;
    if (named >= 0) {
        r->slip_mask = (uint8_t)(r->slip_mask | (1u << named));
        /* the second named wheel replaces the first if its slip is larger (rad/s of wheel:
         * |d| for wheel j, |d / lambda| for wheel i); in float, as slip_id.c, only then */
        if (r->slip_wheel < 0 || pair1_slips_more(q, named_p, mis)) {
            r->slip_wheel = (int8_t)named;
            r->evidence = ev;
        }
    } else if (ev == MN_SLIP_EV_NO_INFO && r->evidence == MN_SLIP_EV_NONE) {
        r->evidence = ev;
    }
    mn__slip_pair_hold(&q->f.slip, p, named, strong);
}

/* Naming wheel i (j) of pair p adds (subtracts) pair_q[p] d_p to the least-squares translation:
 * mismatch x scale in 2^-32 m, rounded to 2^-16 m (inlined with a constant p). */
static MN__INLINE void slip_pair_ls_q(const mn_odomq_t *q, const int32_t mis[MN_WHEEL_COUNT], int named, int p,
                                      int32_t *cx, int32_t *cy)
{
    if (named < 0) {
        return;
    }
    /* |mismatch| <= 2^29 bam (0.79 rad in one update; beyond, saturated): with the scales below
     * 4, mismatch x scale + 2^15 stays inside int32 */
    int32_t m = mis[q->pair_tri[p]];
    m = m > (INT32_C(1) << 29) ? (INT32_C(1) << 29) : (m < -(INT32_C(1) << 29) ? -(INT32_C(1) << 29) : m);
    const bool neg = named == q->f.slip.pair[p][1];
    uint16_t z = 0;
    const int16_t ax = mn__hi16_round(mul_k32(m, q->pair_kc[p][0], &z)); /* rounded */
    z = 0;
    const int16_t ay = mn__hi16_round(mul_k32(m, q->pair_kc[p][1], &z));
    if ((q->pair_kc_sgn[p][0] < 0) != neg) {
        *cx -= ax;
    } else {
        *cx += ax;
    }
    if ((q->pair_kc_sgn[p][1] < 0) != neg) {
        *cy -= ay;
    } else {
        *cy += ay;
    }
}

/* A slip tick of MN_ODOM_SLIP_ID with the pairwise decision on the integer figures: the same
 * verdict, history and least-squares correction as update_pairwise (slip_id.c) with allow_ls.
 * The two pairs unrolled (constant offsets into the state). */
MN__NOINLINE static void slip_tick_q(mn_odomq_t *q, const mn_odomq_input_t *in, const int16_t d[MN_WHEEL_COUNT],
                                     const int32_t mis[MN_WHEEL_COUNT], mn_odomq_report_t *r, slip_res_t *res)
{
    int8_t named_p[2] = {-1, -1};
    slip_pair_q(q, in, d, mis, r, named_p, 0);
    slip_pair_q(q, in, d, mis, r, named_p, 1);
    r->triplet_used = r->slip_wheel;
    res->cx = res->cy = 0;
    if (named_p[0] < 0 && named_p[1] < 0) {
        res->how = MN__CHASSIS_LS;
        return;
    }
    int32_t cx = 0, cy = 0;
    slip_pair_ls_q(q, mis, named_p[0], 0, &cx, &cy);
    slip_pair_ls_q(q, mis, named_p[1], 1, &cx, &cy);
    res->how = MN__CHASSIS_LS_PLUS;
    res->cx = mn__sat16(cx);
    res->cy = mn__sat16(cy);
}

/* x + floor((frac + inc) / 2^14), frac := the remainder (2^-30 m); |inc| < 2^29. */
static MN__INLINE int32_t add_q30(int32_t x, uint16_t *frac, int32_t inc)
{
    const uint32_t t4 = ((uint32_t)(inc + (int32_t)*frac)) << 2; /* 2^-32 m, modulo 2^32 */
    *frac = (uint16_t)((uint16_t)t4 >> 2);
    return x + mn__shr16_floor_bits(t4);
}

/* Triplet t's rotation (om[j], j = tri_of[t], 0xFF: none) and gyro mismatch into the report. */
static MN__INLINE void tri_report(mn_odomq_report_t *r, uint8_t t, uint8_t j, const int32_t om[MN_WHEEL_COUNT],
                                  int32_t g_bam, bool gyro)
{
    const int32_t o = j != 0xFF ? om[j] : 0;
    r->triplet_dtheta_bam[t] = o;
    r->gyro_mismatch_bam[t] = gyro ? o - g_bam : 0;
}

/* The update after its checks: cannot fail. Report into r, state committed. */
MN__NOINLINE static void odq_update_checked(mn_odomq_t *q, const mn_odomq_input_t *in, const int16_t d[MN_WHEEL_COUNT],
                                        mn_odomq_report_t *r)
{
    const bool gyro = in->gyro_valid;
    const uint8_t mode = gyro ? q->mode : (uint8_t)MN_ODOM_WHEELS;
    r->slip_mask = 0;
    r->slip_wheel = -1;
    r->triplet_used = -1;
    r->evidence = MN_SLIP_EV_NONE;
    r->mode_used = mode;
    r->gyro_used = mode != MN_ODOM_WHEELS;

    const int16_t s_res = row_sum(q->row_pm[MN_ODOMQ_ROW_RESIDUAL], q->row_nm[MN_ODOMQ_ROW_RESIDUAL], d);
    uint16_t rem_g = q->theta_rem;
    const int32_t g_bam = gyro ? mul_k32(in->gyro_q16radps, q->k_gyro, &rem_g) : 0;
    int32_t om[MN_WHEEL_COUNT];
    for (uint8_t j = 0; j < q->tri_count; j++) {
        uint16_t z = 0;
        om[j] = mul_k(row_sum(q->tri_row_pm[j], q->tri_row_nm[j], d), q->k_tri_row[j], &z);
    }
    tri_report(r, 0, q->tri_of[0], om, g_bam, gyro); /* unrolled: constant offsets into r */
    tri_report(r, 1, q->tri_of[1], om, g_bam, gyro);
    tri_report(r, 2, q->tri_of[2], om, g_bam, gyro);
    tri_report(r, 3, q->tri_of[3], om, g_bam, gyro);

    slip_res_t sr = {MN__CHASSIS_LS, 0, 0};
    int best = -1;
    if (mode == MN_ODOM_SLIP_ID) {
        if (mn__uabs32(r->gyro_mismatch_bam[q->pair_tri[0]]) > (uint32_t)q->pair_limit_bam[0] ||
            mn__uabs32(r->gyro_mismatch_bam[q->pair_tri[1]]) > (uint32_t)q->pair_limit_bam[1]) {
            if (q->slipq) {
                slip_tick_q(q, in, d, r->gyro_mismatch_bam, r, &sr);
            } else {
                slip_tick(q, in, d, s_res, r->triplet_dtheta_bam, r->gyro_mismatch_bam, r, &sr);
            }
        } else {
            /* the quiet verdict: no wheel named, the history ages (mn__slip_id_quiet) */
            mn__slip_pair_hold(&q->f.slip, 0, -1, false);
            mn__slip_pair_hold(&q->f.slip, 1, -1, false);
        }
    } else if (mode == MN_ODOM_PAPER_TRIPLET) {
        /* the triplet whose rotation is closest to the gyro's, in the paper's order; a later one
         * wins only if strictly closer (integer figures: exact ties) */
        uint32_t beat = 0;
        for (int n = 0; n < MN_WHEEL_COUNT; n++) {
            const int ex = mn_paper_wheel_map[n].wheel;
            if (q->tri_of[ex] == 0xFF) {
                continue;
            }
            const uint32_t m = mn__uabs32(r->gyro_mismatch_bam[ex]);
            if (best < 0 || m < beat) {
                best = ex;
                beat = m;
            }
        }
        if (best >= 0) {
            r->triplet_used = (int8_t)best;
            if (s_res > q->residual_limit_counts || s_res < -q->residual_limit_counts) {
                r->slip_wheel = (int8_t)best;
                r->slip_mask = (uint8_t)(1u << best);
            }
        }
    }

    int32_t dx, dy;
    if (best >= 0) {
        const uint8_t rx = (uint8_t)(MN_ODOMQ_ROW_TRI + 3 * best);
        dx = q24_to_q16(mul_k(row_sum(q->row_pm[rx], q->row_nm[rx], d), q->k_tri[best][0], &q->dx_rem), &q->dx_rem8);
        dy = q24_to_q16(mul_k(row_sum(q->row_pm[rx + 1], q->row_nm[rx + 1], d), q->k_tri[best][1], &q->dy_rem),
                        &q->dy_rem8);
    } else if (sr.how == MN__CHASSIS_FULL) {
        dx = sr.cx;
        dy = sr.cy;
    } else {
        dx = q24_to_q16(mul_k(row_sum(q->row_pm[MN_ODOMQ_ROW_VX], q->row_nm[MN_ODOMQ_ROW_VX], d), q->k_fwd[0], &q->dx_rem),
                        &q->dx_rem8) +
             sr.cx;
        dy = q24_to_q16(mul_k(row_sum(q->row_pm[MN_ODOMQ_ROW_VY], q->row_nm[MN_ODOMQ_ROW_VY], d), q->k_fwd[1], &q->dy_rem),
                        &q->dy_rem8) +
             sr.cy;
    }
    /* a slip tick's translation is saturated to the format (the rows cannot exceed it) */
    dx = dx > MN_ODOMQ_MAX_DISP_Q16 ? MN_ODOMQ_MAX_DISP_Q16 : (dx < -MN_ODOMQ_MAX_DISP_Q16 ? -MN_ODOMQ_MAX_DISP_Q16 : dx);
    dy = dy > MN_ODOMQ_MAX_DISP_Q16 ? MN_ODOMQ_MAX_DISP_Q16 : (dy < -MN_ODOMQ_MAX_DISP_Q16 ? -MN_ODOMQ_MAX_DISP_Q16 : dy);
    int32_t dth;
    if (mode == MN_ODOM_WHEELS) {
        dth = mul_k(row_sum(q->row_pm[MN_ODOMQ_ROW_OMEGA], q->row_nm[MN_ODOMQ_ROW_OMEGA], d), q->k_omega, &q->theta_rem);
    } else {
        dth = g_bam;
        q->theta_rem = rem_g;
    }

    /* Exact arc. d = dth in rad as Q15 (= d/2 in Q16) = dth pi / 2^16, rounded: dth pi with
     * pi = 3 + 9279 / 2^16 (relative 2e-6; |dth pi| < 2^31 for |dth| <= 0.5 rad), then its high
     * half rounded (in int16 for |d| <= 0.5 rad) */
    int16_t dd;
    {
        static const mn_odomq_scale_t k_pi = {3, 9279};
        uint16_t z = 0;
        dd = mn__hi16_round(mul_k32(dth, k_pi, &z));
    }
    int16_t a1, b1; /* 1 - sin(d)/d and (1 - cos d)/d, Q16 */
    {
        const int16_t d2 = mn__hi16_floor(mn__mul_ss(dd, dd) * 2); /* d^2, Q15 */
        a1 = mn__hi16_round(mn__mul_ss(d2, 21845)); /* d^2 / 6 */
        b1 = dd;                                                             /* d / 2 */
        if (dd > 1024 || dd < -1024) {
            /* |d| > 1/32 rad: the next terms (below 1e-8 and 0.07 LSB otherwise) */
            const int16_t d3 = mn__hi16_floor(mn__mul_ss(d2, dd) * 2);
            const int16_t d4 = mn__hi16_floor(mn__mul_ss(d2, d2) * 2);
            const int16_t d5 = mn__hi16_floor(mn__mul_ss(d4, dd) * 2);
            a1 = (int16_t)(a1 - mn__hi16_round(mn__mul_ss(d4, 1092)));  /* - d^4/120 */
            b1 = (int16_t)(b1 - mn__hi16_round(mn__mul_ss(d3, 5461))   /* - d^3/24 */
                           + mn__hi16_round(mn__mul_ss(d5, 182)));     /* + d^5/720 */
        }
    }
    const int16_t c = q->pose.cos_q14, s = q->pose.sin_q14;
    const int32_t ux30 = ((int32_t)c * INT32_C(65536)) - mn__mul_ss(c, a1) - mn__mul_ss(s, b1);
    const int32_t uy30 = ((int32_t)s * INT32_C(65536)) - mn__mul_ss(s, a1) + mn__mul_ss(c, b1);
    const int16_t ux = mn__hi16_round(ux30), uy = mn__hi16_round(uy30);
    const int16_t dx16 = mn__lo16(dx), dy16 = mn__lo16(dy);
    q->pose.x_q16m = add_q30(q->pose.x_q16m, &q->x_frac, mn__mul_ss(ux, dx16) - mn__mul_ss(uy, dy16));
    q->pose.y_q16m = add_q30(q->pose.y_q16m, &q->y_frac, mn__mul_ss(uy, dx16) + mn__mul_ss(ux, dy16));
    q->pose.theta_bam += (uint32_t)dth;
    mn_q_sincos(q->pose.theta_bam, &q->pose.cos_q14, &q->pose.sin_q14);
    q->last_counts[0] = in->counts[0];
    q->last_counts[1] = in->counts[1];
    q->last_counts[2] = in->counts[2];
    q->last_counts[3] = in->counts[3];

    r->delta_counts[0] = d[0];
    r->delta_counts[1] = d[1];
    r->delta_counts[2] = d[2];
    r->delta_counts[3] = d[3];
    r->residual_counts = s_res;
    r->dx_q16m = dx16;
    r->dy_q16m = dy16;
    r->dtheta_bam = dth;
}

/* rep == NULL: a report on this frame, not on mn_odomq_update's (keeps that one under 64 bytes). */
MN__NOINLINE static void odq_update_unreported(mn_odomq_t *q, const mn_odomq_input_t *in, const int16_t d[MN_WHEEL_COUNT])
{
    mn_odomq_report_t local;
    odq_update_checked(q, in, d, &local);
}

/* The input checks; the count deltas into d. */
MN__NOINLINE static mn_status_t odq_check(const mn_odomq_t *q, const mn_odomq_input_t *in, int16_t d[MN_WHEEL_COUNT])
{
    /* deltas modulo 2^32 (wrap-around safe); -lim <= delta <= lim <=> (u + lim) mod 2^32 <= 2 lim */
    const uint32_t lim = (uint32_t)q->max_delta_counts;
    for (uint8_t i = 0; i < MN_WHEEL_COUNT; i++) {
        const uint32_t u = (uint32_t)in->counts[i] - (uint32_t)q->last_counts[i];
        if (u + lim > 2 * lim) {
            return MN_ERR_RANGE;
        }
        const uint16_t u16 = (uint16_t)u;
        d[i] = mn__s16_from_bits(u16); /* the low half is the delta (two's complement) */
    }
    if (in->gyro_valid && (in->gyro_q16radps > q->max_gyro_q16radps || in->gyro_q16radps < -q->max_gyro_q16radps)) {
        return MN_ERR_RANGE;
    }
    if (mn__uabs32(q->pose.x_q16m) > (uint32_t)MN_ODOMQ_MAX_POS_Q16 || mn__uabs32(q->pose.y_q16m) > (uint32_t)MN_ODOMQ_MAX_POS_Q16) {
        return MN_ERR_RANGE;
    }
    return MN_OK;
}

mn_status_t mn_odomq_update(mn_odomq_t *q, const mn_odomq_input_t *in, mn_odomq_report_t *rep)
{
    if (q == NULL || in == NULL) {
        return MN_ERR_NULL;
    }
    if (!q->initialised) {
        return MN_ERR_STATE;
    }
    int16_t d[MN_WHEEL_COUNT];
    const mn_status_t st = odq_check(q, in, d);
    if (st != MN_OK) {
        return st;
    }
    if (rep == NULL) {
        odq_update_unreported(q, in, d);
    } else {
        odq_update_checked(q, in, d, rep);
    }
    return MN_OK;
}
