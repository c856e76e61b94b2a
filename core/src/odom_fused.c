/*
 * odom_fused.c - the fused odometry estimator (mecanav/odom_fused.h). Derivation, with the
 * Jacobians used below: docs/derivations/fused.md.
 *
 * One update: (1) the inner odometry (MN_ODOM_SLIP_ID) turns the counts into wheel speeds and
 * the identifier's verdict; (2) the accelerometer reading is checked; (3) predict the velocity
 * (frame rotation by the gyro's angle, plus the accelerometer's velocity change when it is used);
 * (4) test each wheel's innovation against the gate, de-weight the gated, named or frozen
 * wheels; (5) four scalar measurement updates; (6) integrate the pose on the exact arc with the
 * updated velocity and propagate the covariance.
 */
#include "mecanav/odom_fused.h"

#include <math.h>
#include <string.h>

#include "mn_math.h"

#define N MN_FUSED_N

mn_status_t mn_fused_config_default(mn_fused_config_t *cfg)
{
    if (cfg == NULL) {
        return MN_ERR_NULL;
    }
    memset(cfg, 0, sizeof *cfg);
    mn_status_t st = mn_odom_config_default(&cfg->odom);
    if (st != MN_OK) {
        return st;
    }
    cfg->odom.mode = MN_ODOM_SLIP_ID;
    cfg->enc_sigma_radps = MN_R(0.1);
    cfg->slip_sigma_radps = MN_R(3.0);
    cfg->gate_sigmas = MN_R(3.0);
    cfg->gate_floor_radps = MN_R(0.1);
    cfg->accel_model_sigma_mps2 = MN_R(0.05);
    cfg->radius_sigma = MN_R(0.0029);                   /* +-0.5 % uniform: 0.005 / sqrt(3) */
    cfg->gyro_noise_radps_rthz = MN_R(2.618e-4);        /* 0.015 deg/s/rtHz */
    cfg->gyro_bias_sigma_radps = MN_R(8.3e-5);          /* 5 s calibration: 0.015 deg/s/rtHz / rt(2 x 5 s) */
    cfg->gyro_bias_walk_radps_rts = MN_R(8.7e-6);       /* 0.0005 deg/s/rts */
    cfg->accel_noise_mps2_rthz = MN_R(2.45e-4);         /* ADXL355: 25 ug/rtHz */
    cfg->accel_bias_sigma_mps2 = MN_R(0.01);
    cfg->accel_bias_walk_mps2_rts = MN_R(0.001);
    cfg->accel_range_mps2 = MN_R(19.6133);              /* ADXL355 +-2 g */
    cfg->accel_plausible_mps2 = MN_R(15.0);
    cfg->accel_stuck_updates = 5;
    cfg->drive_accel_sigma_mps2 = MN_R(4.0);
    cfg->slip_hold_updates = 3;
    cfg->path_noise_m_rtm = MN_R(0.0015);
    cfg->slip_path_noise_m_rtm = MN_R(0.0025);
    cfg->creep_gain = MN_R(1.0);
    return MN_OK;
}

static bool cfg_ok(const mn_fused_config_t *c)
{
    const mn_real_t pos[] = {c->enc_sigma_radps, c->slip_sigma_radps, c->accel_model_sigma_mps2, c->accel_range_mps2,
                             c->accel_plausible_mps2, c->drive_accel_sigma_mps2, c->gate_sigmas};
    const mn_real_t nonneg[] = {c->radius_sigma, c->gyro_noise_radps_rthz, c->gyro_bias_sigma_radps,
                                c->gyro_bias_walk_radps_rts, c->accel_noise_mps2_rthz, c->accel_bias_sigma_mps2,
                                c->accel_bias_walk_mps2_rts, c->gate_floor_radps, c->path_noise_m_rtm,
                                c->slip_path_noise_m_rtm, c->creep_gain};
    for (unsigned i = 0; i < sizeof pos / sizeof pos[0]; i++) {
        if (!mn_is_finite(pos[i]) || !(pos[i] > 0)) {
            return false;
        }
    }
    for (unsigned i = 0; i < sizeof nonneg / sizeof nonneg[0]; i++) {
        if (!mn_is_finite(nonneg[i]) || !(nonneg[i] >= 0)) {
            return false;
        }
    }
    return c->accel_stuck_updates >= 2;
}

static void set_prior(mn_fused_t *f, const mn_pose2d_t *pose)
{
    const mn_fused_config_t *c = &f->cfg;
    memset(f->x, 0, sizeof f->x);
    memset(f->P, 0, sizeof f->P);
    f->x[MN_FUSED_X] = pose->x_m;
    f->x[MN_FUSED_Y] = pose->y_m;
    f->x[MN_FUSED_TH] = pose->theta_rad;
    f->P[MN_FUSED_VX][MN_FUSED_VX] = f->P[MN_FUSED_VY][MN_FUSED_VY] = MN_R(1e-4); /* at rest: 1 cm/s */
    f->P[MN_FUSED_BAX][MN_FUSED_BAX] = f->P[MN_FUSED_BAY][MN_FUSED_BAY] = c->accel_bias_sigma_mps2 * c->accel_bias_sigma_mps2;
    f->P[MN_FUSED_BG][MN_FUSED_BG] = c->gyro_bias_sigma_radps * c->gyro_bias_sigma_radps;
    for (int i = 0; i < MN_WHEEL_COUNT; i++) {
        f->P[MN_FUSED_E0 + i][MN_FUSED_E0 + i] = c->radius_sigma * c->radius_sigma;
        f->hold[i] = 0;
    }
    f->omega_radps = 0;
    f->omega_var = 0;
    f->have_prev_accel = false;
    f->stuck_run = 0;
    f->last_raw_accel[0] = f->last_raw_accel[1] = 0;
}

mn_status_t mn_fused_init(mn_fused_t *f, const mn_kinematics_t *kin, const mn_fused_config_t *cfg,
                          const int32_t counts[MN_WHEEL_COUNT], const mn_pose2d_t *pose)
{
    if (f == NULL || kin == NULL || cfg == NULL || counts == NULL || pose == NULL) {
        return MN_ERR_NULL;
    }
    if (!cfg_ok(cfg)) {
        return MN_ERR_RANGE;
    }
    mn_odom_config_t oc = cfg->odom;
    oc.mode = MN_ODOM_SLIP_ID;
    mn_odometry_t inner;
    mn_status_t st = mn_odom_init(&inner, kin, &oc, counts, pose);
    if (st != MN_OK) {
        return st;
    }
    memset(f, 0, sizeof *f);
    f->cfg = *cfg;
    f->cfg.odom.mode = MN_ODOM_SLIP_ID;
    f->odom = inner;
    f->kin = kin;
    set_prior(f, pose);
    f->initialised = true;
    return MN_OK;
}

mn_status_t mn_fused_reset(mn_fused_t *f, const int32_t counts[MN_WHEEL_COUNT], const mn_pose2d_t *pose)
{
    if (f == NULL || counts == NULL || pose == NULL) {
        return MN_ERR_NULL;
    }
    if (!f->initialised) {
        return MN_ERR_STATE;
    }
    mn_status_t st = mn_odom_reset(&f->odom, counts, pose);
    if (st != MN_OK) {
        return st;
    }
    set_prior(f, pose);
    return MN_OK;
}

/* P <- F P F^T where F is the identity except rows rows[0..nr) = sum_b coef[a][b] e_{src[b]}. */
static void mix(mn_real_t P[N][N], const uint8_t *rows, int nr, const uint8_t *src, int ns, const mn_real_t *coef)
{
    mn_real_t tmp[4][N];
    for (int a = 0; a < nr; a++) {
        for (int c = 0; c < N; c++) {
            mn_real_t s = 0;
            for (int b = 0; b < ns; b++) {
                s += coef[a * ns + b] * P[src[b]][c];
            }
            tmp[a][c] = s;
        }
    }
    for (int a = 0; a < nr; a++) {
        memcpy(P[rows[a]], tmp[a], sizeof tmp[a]);
    }
    for (int a = 0; a < nr; a++) {
        for (int r = 0; r < N; r++) {
            mn_real_t s = 0;
            for (int b = 0; b < ns; b++) {
                s += coef[a * ns + b] * P[r][src[b]];
            }
            tmp[a][r] = s;
        }
    }
    for (int a = 0; a < nr; a++) {
        for (int r = 0; r < N; r++) {
            P[r][rows[a]] = tmp[a][r];
        }
    }
    /* (F P) F^T is symmetric up to rounding: make it exactly so on the rows that changed */
    for (int a = 0; a < nr; a++) {
        for (int c = 0; c < N; c++) {
            const mn_real_t v = MN_R(0.5) * (P[rows[a]][c] + P[c][rows[a]]);
            P[rows[a]][c] = v;
            P[c][rows[a]] = v;
        }
    }
}

/* One scalar measurement z = h(x) + noise(var r) linearised as H (dense row), innovation y. */
static void scalar_update(mn_fused_t *f, const mn_real_t H[N], mn_real_t y, mn_real_t r)
{
    mn_real_t ph[N];
    mn_real_t s = r;
    for (int i = 0; i < N; i++) {
        mn_real_t t = 0;
        for (int j = 0; j < N; j++) {
            t += f->P[i][j] * H[j];
        }
        ph[i] = t;
        s += H[i] * t;
    }
    if (!(s > 0)) {
        return;
    }
    const mn_real_t inv_s = MN_R(1.0) / s;
    for (int i = 0; i < N; i++) {
        f->x[i] += ph[i] * inv_s * y;
    }
    for (int i = 0; i < N; i++) {
        for (int j = i; j < N; j++) {
            mn_real_t v = f->P[i][j] - ph[i] * ph[j] * inv_s;
            f->P[i][j] = v;
            f->P[j][i] = v;
        }
    }
    for (int i = 0; i < N; i++) {
        if (f->P[i][i] < 0) {
            f->P[i][i] = 0;
        }
    }
}

static mn_accel_status_t accel_check(mn_fused_t *f, const mn_fused_input_t *in)
{
    const mn_fused_config_t *c = &f->cfg;
    if (!in->accel_valid) {
        f->stuck_run = 0;
        return MN_ACCEL_ABSENT;
    }
    const mn_real_t ax = in->accel_mps2[0], ay = in->accel_mps2[1];
    if (!mn_is_finite(ax) || !mn_is_finite(ay)) {
        f->stuck_run = 0;
        return MN_ACCEL_NONFINITE;
    }
    if (memcmp(&ax, &f->last_raw_accel[0], sizeof ax) == 0 && memcmp(&ay, &f->last_raw_accel[1], sizeof ay) == 0) {
        if (f->stuck_run < 255) {
            f->stuck_run++;
        }
    } else {
        f->stuck_run = 1;
    }
    f->last_raw_accel[0] = ax;
    f->last_raw_accel[1] = ay;
    const mn_real_t sat = MN_R(0.98) * c->accel_range_mps2;
    if (mn_fabs(ax) >= sat || mn_fabs(ay) >= sat) {
        return MN_ACCEL_SATURATED;
    }
    if (f->stuck_run >= c->accel_stuck_updates) {
        return MN_ACCEL_STUCK;
    }
    if (ax * ax + ay * ay > c->accel_plausible_mps2 * c->accel_plausible_mps2) {
        return MN_ACCEL_IMPLAUSIBLE;
    }
    return MN_ACCEL_OK;
}

static void cov_out(const mn_real_t P[N][N], int a, int b, int c, mn_real_t out[6])
{
    out[0] = P[a][a];
    out[1] = P[a][b];
    out[2] = P[a][c];
    out[3] = P[b][b];
    out[4] = P[b][c];
    out[5] = P[c][c];
}

mn_status_t mn_fused_update(mn_fused_t *f, const mn_fused_input_t *in, mn_real_t dt_s, mn_fused_report_t *report)
{
    if (f == NULL || in == NULL) {
        return MN_ERR_NULL;
    }
    if (!f->initialised) {
        return MN_ERR_STATE;
    }
    if (in->gyro_dtheta_valid && !mn_is_finite(in->gyro_dtheta_rad)) {
        return MN_ERR_NONFINITE;
    }
    /* (1) wheel speeds and the identifier's verdict; on an error nothing has changed */
    mn_odom_report_t orep;
    mn_status_t st = mn_odom_update(&f->odom, &in->odom, dt_s, &orep);
    if (st != MN_OK) {
        return st;
    }
    const mn_fused_config_t *c = &f->cfg;
    const mn_kinematics_t *kin = f->kin;
    mn_real_t *x = f->x;

    /* gyro angle over the update, bias removed; without gyro: the inner odometry's wheel rotation */
    mn_real_t dth, var_dth;
    const bool gyro_ok = in->odom.gyro_valid;
    if (gyro_ok) {
        dth = in->gyro_dtheta_valid ? in->gyro_dtheta_rad : in->odom.gyro_rate_radps * dt_s;
        dth -= x[MN_FUSED_BG] * dt_s;
        /* one-sided noise density n (datasheet): angle random walk variance n^2 t / 2 */
        var_dth = MN_R(0.5) * c->gyro_noise_radps_rthz * c->gyro_noise_radps_rthz * dt_s;
    } else {
        dth = orep.chassis.omega_radps * dt_s;
        const mn_real_t sw = MN_R(0.05) * dt_s; /* 0.05 rad/s: wheels' rotation under slip */
        var_dth = sw * sw;
    }
    const mn_real_t omega = dth / dt_s;
    f->omega_radps = omega;
    f->omega_var = var_dth / (dt_s * dt_s) + (gyro_ok ? f->P[MN_FUSED_BG][MN_FUSED_BG] : 0);

    /* (2) the accelerometer */
    const mn_accel_status_t ast = accel_check(f, in);
    const bool use_accel = ast == MN_ACCEL_OK;

    /* (3) velocity prediction: body-frame rotation by -dth, plus (a - b) dt */
    {
        const mn_real_t cd = MN_R(1.0) - MN_R(0.5) * dth * dth, sd = dth; /* |dth| << 1 per update */
        const mn_real_t vx = x[MN_FUSED_VX], vy = x[MN_FUSED_VY];
        mn_real_t nvx = cd * vx + sd * vy, nvy = -sd * vx + cd * vy;
        const uint8_t rows[2] = {MN_FUSED_VX, MN_FUSED_VY};
        mn_real_t qv;
        if (use_accel) {
            mn_real_t ax = in->accel_mps2[0], ay = in->accel_mps2[1];
            if (f->have_prev_accel) { /* the wheels' mean speeds are half an update apart from
                                         the ends: the acceleration between them is the mean of
                                         this and the previous update's readings */
                ax = MN_R(0.5) * (ax + f->prev_accel[0]);
                ay = MN_R(0.5) * (ay + f->prev_accel[1]);
            }
            nvx += (ax - x[MN_FUSED_BAX]) * dt_s;
            nvy += (ay - x[MN_FUSED_BAY]) * dt_s;
            const uint8_t src[4] = {MN_FUSED_VX, MN_FUSED_VY, MN_FUSED_BAX, MN_FUSED_BAY};
            const mn_real_t F[8] = {cd, sd, -dt_s, 0, -sd, cd, 0, -dt_s};
            mix(f->P, rows, 2, src, 4, F);
            const mn_real_t m = c->accel_model_sigma_mps2 * dt_s;
            qv = MN_R(0.5) * c->accel_noise_mps2_rthz * c->accel_noise_mps2_rthz * dt_s + m * m;
            f->prev_accel[0] = in->accel_mps2[0];
            f->prev_accel[1] = in->accel_mps2[1];
            f->have_prev_accel = true;
        } else {
            const uint8_t src[2] = {MN_FUSED_VX, MN_FUSED_VY};
            const mn_real_t F[4] = {cd, sd, -sd, cd};
            mix(f->P, rows, 2, src, 2, F);
            const mn_real_t m = c->drive_accel_sigma_mps2 * dt_s;
            qv = m * m;
            f->have_prev_accel = false;
        }
        x[MN_FUSED_VX] = nvx;
        x[MN_FUSED_VY] = nvy;
        f->P[MN_FUSED_VX][MN_FUSED_VX] += qv;
        f->P[MN_FUSED_VY][MN_FUSED_VY] += qv;
        const mn_real_t qb = c->accel_bias_walk_mps2_rts * c->accel_bias_walk_mps2_rts * dt_s;
        f->P[MN_FUSED_BAX][MN_FUSED_BAX] += qb;
        f->P[MN_FUSED_BAY][MN_FUSED_BAY] += qb;
        f->P[MN_FUSED_BG][MN_FUSED_BG] += c->gyro_bias_walk_radps_rts * c->gyro_bias_walk_radps_rts * dt_s;
    }

    /* (4) innovations against the prediction, gate, de-weighting */
    const mn_real_t q = f->odom.k_radps_per_count;            /* one count per update, rad/s */
    const mn_real_t r0 = q * q * (MN_R(1.0) / 6) + c->enc_sigma_radps * c->enc_sigma_radps;
    mn_real_t H[MN_WHEEL_COUNT][N];
    mn_real_t r_w[MN_WHEEL_COUNT];
    uint8_t gate_mask = 0, dew_mask = 0;
    mn_real_t innov[MN_WHEEL_COUNT];
    for (int i = 0; i < MN_WHEEL_COUNT; i++) {
        const mn_real_t g = kin->inv[i][0] * x[MN_FUSED_VX] + kin->inv[i][1] * x[MN_FUSED_VY] + kin->inv[i][2] * omega;
        const mn_real_t e = x[MN_FUSED_E0 + i];
        memset(H[i], 0, sizeof H[i]);
        H[i][MN_FUSED_VX] = (MN_R(1.0) - e) * kin->inv[i][0];
        H[i][MN_FUSED_VY] = (MN_R(1.0) - e) * kin->inv[i][1];
        H[i][MN_FUSED_E0 + i] = -g;
        innov[i] = orep.wheel_radps[i] - (MN_R(1.0) - e) * g;
        mn_real_t s = r0 + kin->inv[i][2] * kin->inv[i][2] * f->omega_var;
        r_w[i] = s;
        for (int a = 0; a < N; a++) {
            if (H[i][a] != 0) {
                for (int b = 0; b < N; b++) {
                    s += H[i][a] * f->P[a][b] * H[i][b];
                }
            }
        }
        const mn_real_t gate = c->gate_sigmas * mn_sqrt(s) + c->gate_floor_radps;
        if (use_accel && mn_fabs(innov[i]) > gate) {
            gate_mask |= (uint8_t)(1u << i);
        }
    }
    const uint8_t named = (uint8_t)(orep.slip_mask | orep.frozen_mask);
    for (int i = 0; i < MN_WHEEL_COUNT; i++) {
        const uint8_t bit = (uint8_t)(1u << i);
        if ((gate_mask | named) & bit) {
            f->hold[i] = c->slip_hold_updates;
        }
        /* the hold only with the accelerometer: without it the identifier keeps its own history */
        if (((gate_mask | named) & bit) || (use_accel && f->hold[i] > 0)) {
            dew_mask |= bit;
            const mn_real_t s2 = c->slip_sigma_radps * c->slip_sigma_radps;
            r_w[i] += s2 + innov[i] * innov[i];
        }
        if (f->hold[i] > 0 && !((gate_mask | named) & bit)) {
            f->hold[i]--;
        }
    }

    /* (5) the four wheels, one scalar update each (innovations recomputed as the state moves).
     * A de-weighted wheel's radius error is not updated (its slip would be learnt as a radius
     * error); without the accelerometer none is (a slip the identifier does not name would be
     * learnt the same way): their columns of H are left out, their variance stays in P. */
    for (int i = 0; i < MN_WHEEL_COUNT; i++) {
        const mn_real_t e = x[MN_FUSED_E0 + i];
        const mn_real_t g = kin->inv[i][0] * x[MN_FUSED_VX] + kin->inv[i][1] * x[MN_FUSED_VY] + kin->inv[i][2] * omega;
        H[i][MN_FUSED_VX] = (MN_R(1.0) - e) * kin->inv[i][0];
        H[i][MN_FUSED_VY] = (MN_R(1.0) - e) * kin->inv[i][1];
        const bool frozen_e = use_accel ? ((dew_mask >> i) & 1u) != 0 : true;
        H[i][MN_FUSED_E0 + i] = frozen_e ? MN_R(0.0) : -g;
        scalar_update(f, H[i], orep.wheel_radps[i] - (MN_R(1.0) - e) * g, r_w[i]);
    }

    /* (6) pose on the exact arc with the updated velocity; covariance with the mid-arc heading */
    {
        const mn_real_t vx = x[MN_FUSED_VX], vy = x[MN_FUSED_VY];
        const mn_real_t th_mid = x[MN_FUSED_TH] + MN_R(0.5) * dth;
        const mn_real_t cm = mn_cos(th_mid), sm = mn_sin(th_mid);
        const uint8_t rows[3] = {MN_FUSED_X, MN_FUSED_Y, MN_FUSED_TH};
        const uint8_t src[6] = {MN_FUSED_X, MN_FUSED_Y, MN_FUSED_TH, MN_FUSED_VX, MN_FUSED_VY, MN_FUSED_BG};
        const mn_real_t F[18] = {
            1, 0, -dt_s * (sm * vx + cm * vy), dt_s * cm, -dt_s * sm, 0,
            0, 1, dt_s * (cm * vx - sm * vy), dt_s * sm, dt_s * cm, 0,
            0, 0, 1, 0, 0, -dt_s,
        };
        mix(f->P, rows, 3, src, 6, F);
        f->P[MN_FUSED_TH][MN_FUSED_TH] += var_dth;
        int n_dew = 0;
        for (int i = 0; i < MN_WHEEL_COUNT; i++) {
            n_dew += (dew_mask >> i) & 1;
        }
        const mn_real_t ds = mn_sqrt(vx * vx + vy * vy) * dt_s;
        /* creep: the gripping wheels' innovations, as a speed error over this update (wheel
         * radius x innovation, mean square over the wheels used) */
        mn_real_t creep = 0;
        int n_used = 0;
        for (int i = 0; i < MN_WHEEL_COUNT; i++) {
            if (!((dew_mask >> i) & 1u)) {
                creep += innov[i] * innov[i];
                n_used++;
            }
        }
        const mn_real_t rw = kin->wheel[0].radius_m * dt_s;
        creep = n_used > 0 ? c->creep_gain * rw * rw * creep / (mn_real_t)n_used : MN_R(0.0);
        const mn_real_t qp = (c->path_noise_m_rtm * c->path_noise_m_rtm +
                              (mn_real_t)n_dew * c->slip_path_noise_m_rtm * c->slip_path_noise_m_rtm) * ds + creep;
        f->P[MN_FUSED_X][MN_FUSED_X] += qp;
        f->P[MN_FUSED_Y][MN_FUSED_Y] += qp;
        mn_pose2d_t p = {x[MN_FUSED_X], x[MN_FUSED_Y], x[MN_FUSED_TH]};
        const mn_chassis_speeds_t tw = {vx, vy, omega};
        if (mn_odom_integrate_twist(&p, &tw, dt_s) == MN_OK) {
            x[MN_FUSED_X] = p.x_m;
            x[MN_FUSED_Y] = p.y_m;
            x[MN_FUSED_TH] = p.theta_rad;
        }
    }

    if (report != NULL) {
        report->odom = orep;
        report->deweight_mask = dew_mask;
        report->gate_mask = gate_mask;
        uint8_t slip = 0;
        for (int i = 0; i < MN_WHEEL_COUNT; i++) {
            if (((gate_mask | named) >> i) & 1u && mn_fabs(innov[i]) > c->odom.slip.residual_threshold_radps) {
                slip |= (uint8_t)(1u << i);
            }
        }
        report->slip_mask = slip;
        report->accel_status = (uint8_t)ast;
        memcpy(report->innovation_radps, innov, sizeof innov);
        report->twist.vx_mps = x[MN_FUSED_VX];
        report->twist.vy_mps = x[MN_FUSED_VY];
        report->twist.omega_radps = omega;
        cov_out(f->P, MN_FUSED_X, MN_FUSED_Y, MN_FUSED_TH, report->pose_cov);
        report->twist_cov[0] = f->P[MN_FUSED_VX][MN_FUSED_VX];
        report->twist_cov[1] = f->P[MN_FUSED_VX][MN_FUSED_VY];
        report->twist_cov[2] = 0;
        report->twist_cov[3] = f->P[MN_FUSED_VY][MN_FUSED_VY];
        report->twist_cov[4] = 0;
        report->twist_cov[5] = f->omega_var;
    }
    return MN_OK;
}

mn_status_t mn_fused_get_pose(const mn_fused_t *f, mn_pose2d_t *pose, mn_real_t cov[6])
{
    if (f == NULL || pose == NULL) {
        return MN_ERR_NULL;
    }
    if (!f->initialised) {
        return MN_ERR_STATE;
    }
    pose->x_m = f->x[MN_FUSED_X];
    pose->y_m = f->x[MN_FUSED_Y];
    pose->theta_rad = f->x[MN_FUSED_TH];
    if (cov != NULL) {
        cov_out(f->P, MN_FUSED_X, MN_FUSED_Y, MN_FUSED_TH, cov);
    }
    return MN_OK;
}
