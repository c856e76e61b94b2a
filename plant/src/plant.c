/*
 * plant.c - physics of the mecanum robot plant (see mecanav/plant.h; equations in docs/plant.md).
 */
#include "mecanav/plant.h"

#include <math.h>
#include <stddef.h>
#include <string.h>

#define G_MPS2 9.80665
#define PI 3.14159265358979323846
#define DEG_PER_RAD (180.0 / PI)
#define RAD_PER_RPM (2.0 * PI / 60.0)
#define MU_MAX 3.0
#define DT_MAX_S 1.0
#define BATTERY_MAX_V 100.0

/* ---- random numbers: splitmix64 seeding xoshiro256** (public-domain algorithms by Vigna) ---- */

static uint64_t splitmix64(uint64_t *x)
{
    uint64_t z = (*x += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
}

static uint64_t rotl(uint64_t x, int k)
{
    return (x << k) | (x >> (64 - k));
}

static uint64_t rng_next(uint64_t s[4])
{
    uint64_t result = rotl(s[1] * 5, 7) * 9;
    uint64_t t = s[1] << 17;
    s[2] ^= s[0];
    s[3] ^= s[1];
    s[1] ^= s[2];
    s[0] ^= s[3];
    s[2] ^= t;
    s[3] = rotl(s[3], 45);
    return result;
}

/* Uniform in [0, 1). */
static double rng_uniform(uint64_t s[4])
{
    return (double)(rng_next(s) >> 11) * 0x1.0p-53;
}

/* Standard normal (Box-Muller, both values used). */
static double rng_normal(mnp_plant_t *p)
{
    if (p->rng_has_spare) {
        p->rng_has_spare = 0;
        return p->rng_spare;
    }
    double u1 = ((double)(rng_next(p->rng) >> 11) + 1.0) * 0x1.0p-53; /* (0, 1] */
    double u2 = rng_uniform(p->rng);
    double r = sqrt(-2.0 * log(u1));
    p->rng_spare = r * sin(2.0 * PI * u2);
    p->rng_has_spare = 1;
    return r * cos(2.0 * PI * u2);
}

/* nominal * (1 + U(-f, f)) */
/* A standard normal from the stream s without a spare (the accelerometer's stream). */
static double rng_normal_s(uint64_t s[4])
{
    double u1 = ((double)(rng_next(s) >> 11) + 1.0) * 0x1.0p-53; /* (0, 1] */
    double u2 = rng_uniform(s);
    return sqrt(-2.0 * log(u1)) * cos(2.0 * PI * u2);
}

static double spread(uint64_t s[4], double nominal, double f)
{
    return nominal * (1.0 + f * (2.0 * rng_uniform(s) - 1.0));
}

/* ---- floor --------------------------------------------------------------------------------- */

mn_status_t mnp_floor_init(mnp_floor_t *floor, double mu)
{
    if (floor == NULL) {
        return MN_ERR_NULL;
    }
    if (!isfinite(mu)) {
        return MN_ERR_NONFINITE;
    }
    if (!(mu >= 0.0 && mu <= MU_MAX)) {
        return MN_ERR_RANGE;
    }
    memset(floor, 0, sizeof *floor);
    floor->default_mu = mu;
    return MN_OK;
}

mn_status_t mnp_floor_add_rect(mnp_floor_t *floor, double x_min_m, double y_min_m, double x_max_m,
                               double y_max_m, double mu)
{
    if (floor == NULL) {
        return MN_ERR_NULL;
    }
    if (!isfinite(x_min_m) || !isfinite(y_min_m) || !isfinite(x_max_m) || !isfinite(y_max_m) ||
        !isfinite(mu)) {
        return MN_ERR_NONFINITE;
    }
    if (x_min_m > x_max_m || y_min_m > y_max_m || !(mu >= 0.0 && mu <= MU_MAX)) {
        return MN_ERR_RANGE;
    }
    if (floor->count >= MNP_FLOOR_MAX_REGIONS) {
        return MN_ERR_OVERFLOW;
    }
    mnp_floor_region_t *r = &floor->region[floor->count++];
    r->x_min_m = x_min_m;
    r->y_min_m = y_min_m;
    r->x_max_m = x_max_m;
    r->y_max_m = y_max_m;
    r->mu = mu;
    return MN_OK;
}

static double floor_mu(const mnp_floor_t *floor, double x, double y)
{
    for (uint32_t k = floor->count; k-- > 0;) {
        const mnp_floor_region_t *r = &floor->region[k];
        if (x >= r->x_min_m && x <= r->x_max_m && y >= r->y_min_m && y <= r->y_max_m) {
            return r->mu;
        }
    }
    return floor->default_mu;
}

mn_status_t mnp_floor_mu_at(const mnp_floor_t *floor, double x_m, double y_m, double *mu)
{
    if (floor == NULL || mu == NULL) {
        return MN_ERR_NULL;
    }
    if (!isfinite(x_m) || !isfinite(y_m)) {
        return MN_ERR_NONFINITE;
    }
    *mu = floor_mu(floor, x_m, y_m);
    return MN_OK;
}

static mn_status_t floor_check(const mnp_floor_t *floor)
{
    if (floor->count > MNP_FLOOR_MAX_REGIONS) {
        return MN_ERR_RANGE;
    }
    if (!isfinite(floor->default_mu)) {
        return MN_ERR_NONFINITE;
    }
    if (!(floor->default_mu >= 0.0 && floor->default_mu <= MU_MAX)) {
        return MN_ERR_RANGE;
    }
    for (uint32_t k = 0; k < floor->count; ++k) {
        const mnp_floor_region_t *r = &floor->region[k];
        if (!isfinite(r->x_min_m) || !isfinite(r->x_max_m) || !isfinite(r->y_min_m) ||
            !isfinite(r->y_max_m) || !isfinite(r->mu)) {
            return MN_ERR_NONFINITE;
        }
        if (r->x_min_m > r->x_max_m || r->y_min_m > r->y_max_m || !(r->mu >= 0.0 && r->mu <= MU_MAX)) {
            return MN_ERR_RANGE;
        }
    }
    return MN_OK;
}

mn_status_t mnp_set_floor(mnp_plant_t *plant, const mnp_floor_t *floor)
{
    if (plant == NULL || floor == NULL) {
        return MN_ERR_NULL;
    }
    if (!plant->initialised) {
        return MN_ERR_STATE;
    }
    mn_status_t st = floor_check(floor);
    if (st != MN_OK) {
        return st;
    }
    plant->floor = *floor;
    return MN_OK;
}

mn_status_t mnp_inputs_idle(mnp_inputs_t *inputs, double battery_v)
{
    if (inputs == NULL) {
        return MN_ERR_NULL;
    }
    if (!isfinite(battery_v)) {
        return MN_ERR_NONFINITE;
    }
    if (!(battery_v >= 0.0 && battery_v <= BATTERY_MAX_V)) {
        return MN_ERR_RANGE;
    }
    memset(inputs, 0, sizeof *inputs);
    inputs->battery_v = battery_v;
    return MN_OK;
}

/* ---- init ---------------------------------------------------------------------------------- */

static double kinetic_energy(const mnp_plant_t *p)
{
    double e = 0.5 * p->params.mass_kg * (p->vx_mps * p->vx_mps + p->vy_mps * p->vy_mps) +
               0.5 * p->params.yaw_inertia_kgm2 * p->omega_radps * p->omega_radps;
    for (int i = 0; i < MNP_WHEELS; ++i) {
        e += 0.5 * p->j_motor_kgm2 * p->motor_speed_radps[i] * p->motor_speed_radps[i];
    }
    return e;
}

static void encoder_levels(int64_t count, uint8_t *a, uint8_t *b)
{
    unsigned q = (unsigned)(count & 3); /* two's complement: the phase for negative counts too */
    *a = (uint8_t)(q == 1u || q == 2u);
    *b = (uint8_t)(q >= 2u);
}

static void update_outputs(mnp_plant_t *p);

mn_status_t mnp_init(mnp_plant_t *plant, const mnp_params_t *params, const mnp_floor_t *floor,
                     uint64_t seed, const mnp_pose_t *pose)
{
    if (plant == NULL || params == NULL) {
        return MN_ERR_NULL;
    }
    mn_status_t st = mnp_params_check(params, NULL);
    if (st != MN_OK) {
        return st;
    }
    mnp_floor_t fl;
    if (floor != NULL) {
        st = floor_check(floor);
        if (st != MN_OK) {
            return st;
        }
        fl = *floor;
    } else {
        (void)mnp_floor_init(&fl, params->floor_mu);
    }
    mnp_pose_t p0 = {0.0, 0.0, 0.0};
    if (pose != NULL) {
        if (!isfinite(pose->x_m) || !isfinite(pose->y_m) || !isfinite(pose->theta_rad)) {
            return MN_ERR_NONFINITE;
        }
        p0 = *pose;
    }

    mnp_plant_t *p = plant;
    memset(p, 0, sizeof *p);
    p->params = *params;
    p->floor = fl;
    p->pose = p0;

    uint64_t sm = seed;
    for (int k = 0; k < 4; ++k) {
        p->rng[k] = splitmix64(&sm);
    }
    for (int k = 0; k < 4; ++k) {
        p->accel_rng[k] = splitmix64(&sm);
    }

    const mnp_params_t *q = params;
    const double sx[4] = {1.0, 1.0, -1.0, -1.0};
    const double sy[4] = {1.0, -1.0, 1.0, -1.0};
    double tau_nl = q->motor_kt_nm_per_a * q->motor_no_load_current_a;
    double w_nl = q->motor_no_load_speed_rpm * RAD_PER_RPM;
    double ke_nom = 1.0 / (q->motor_kv_rpm_per_v * RAD_PER_RPM);
    for (int i = 0; i < MNP_WHEELS; ++i) {
        p->wheel_x_m[i] = sx[i] * q->lx_m;
        p->wheel_y_m[i] = sy[i] * q->ly_m;
        p->ax[i] = cos(q->roller_angle_rad[i]);
        p->ay[i] = sin(q->roller_angle_rad[i]);
        p->bx[i] = -p->ay[i];
        p->by[i] = p->ax[i];
        /* spread: draw order is part of the determinism contract (docs/plant.md) */
        p->unit.wheel_radius_m[i] = spread(p->rng, q->wheel_radius_m, q->spread_wheel_radius);
        double km = spread(p->rng, 1.0, q->spread_motor_constants);
        p->unit.motor_kt_nm_per_a[i] = q->motor_kt_nm_per_a * km;
        p->unit.motor_ke_vs_per_rad[i] = ke_nom * km;
        p->unit.motor_resistance_ohm[i] = spread(p->rng, q->motor_resistance_ohm, q->spread_motor_constants);
        double kf = spread(p->rng, 1.0, q->spread_friction);
        p->unit.motor_coulomb_nm[i] = kf * (1.0 - q->motor_viscous_share) * tau_nl;
        p->unit.motor_viscous_nms[i] = kf * q->motor_viscous_share * tau_nl / w_nl;
        p->unit.rolling_resistance[i] = spread(p->rng, q->rolling_resistance, q->spread_friction);
    }
    p->unit.gyro_bias0_dps = q->gyro_bias_sigma_dps * rng_normal(p);
    p->unit.accel_bias_mps2[0] = q->accel_enabled ? q->accel_bias_sigma_mps2 * rng_normal_s(p->accel_rng) : 0.0;
    p->unit.accel_bias_mps2[1] = q->accel_enabled ? q->accel_bias_sigma_mps2 * rng_normal_s(p->accel_rng) : 0.0;
    p->gyro_bias_dps = p->unit.gyro_bias0_dps;
    p->gyro_filter_dps[0] = p->gyro_filter_dps[1] = p->gyro_bias_dps;
    p->accel_filter_mps2[0] = p->unit.accel_bias_mps2[0];
    p->accel_filter_mps2[1] = p->unit.accel_bias_mps2[1];

    p->j_motor_kgm2 = q->motor_rotor_inertia_kgm2 + q->gear_inertia_kgm2 +
                      q->wheel_inertia_kgm2 / (q->gear_ratio * q->gear_ratio);
    p->counts_per_rad = 4.0 * (double)q->encoder_cpr / (2.0 * PI);
    for (int i = 0; i < MNP_WHEELS; ++i) {
        p->driver_temp_c[i] = q->driver_ambient_c;
        encoder_levels(0, &p->enc[i].a, &p->enc[i].b);
        p->normal_load_n[i] = q->mass_kg * G_MPS2 / MNP_WHEELS;
    }
    p->energy.kinetic0_j = p->energy.kinetic_j = kinetic_energy(p);
    p->initialised = 1;
    update_outputs(p);
    return MN_OK;
}

/* ---- step ---------------------------------------------------------------------------------- */

static mn_status_t check_inputs(const mnp_inputs_t *in)
{
    if (!isfinite(in->battery_v)) {
        return MN_ERR_NONFINITE;
    }
    if (!(in->battery_v >= 0.0 && in->battery_v <= BATTERY_MAX_V)) {
        return MN_ERR_RANGE;
    }
    for (int i = 0; i < MNP_WHEELS; ++i) {
        const mnp_motor_input_t *m = &in->motor[i];
        if (!isfinite(m->pwm_duty)) {
            return MN_ERR_NONFINITE;
        }
        if (!(m->pwm_duty >= 0.0 && m->pwm_duty <= 1.0) || m->dir > 1 || m->brake > 1) {
            return MN_ERR_RANGE;
        }
    }
    return MN_OK;
}

/* Refresh the exponentials that depend on the substep length. */
static void update_cache(mnp_plant_t *p, double h)
{
    const mnp_params_t *q = &p->params;
    for (int i = 0; i < MNP_WHEELS; ++i) {
        double rt = p->unit.motor_resistance_ohm[i] + 2.0 * q->driver_switch_resistance_ohm;
        p->cache_exp[i] = exp(-h * rt / q->motor_inductance_h);
    }
    /* two equal real poles placed so that the pair is -3 dB at the bandwidth */
    double f_pole = q->gyro_bandwidth_hz / sqrt(sqrt(2.0) - 1.0);
    p->cache_gyro_alpha = exp(-2.0 * PI * f_pole * h);
    p->cache_accel_alpha = exp(-2.0 * PI * q->accel_bandwidth_hz * h);
    p->cache_h_s = h;
}

static double reg_sign(double v, double eps)
{
    return v / sqrt(v * v + eps * eps);
}

/* Motor current over one substep. Returns the mean current; writes the end current, the applied
 * (averaged) terminal voltage and the integral of i^2. */
static double motor_current(const mnp_plant_t *p, int i, const mnp_motor_input_t *in, double vbat,
                            double e, double h, double *i_end, double *v_eff, double *i2_int)
{
    const mnp_params_t *q = &p->params;
    double rt = p->unit.motor_resistance_ohm[i] + 2.0 * q->driver_switch_resistance_ohm;
    double tau = q->motor_inductance_h / rt;
    double E = p->cache_exp[i];
    double i0 = p->motor_current_a[i];
    double ilim = q->driver_current_limit_a;
    double v;
    int off = 0;
    if (p->driver_shutdown[i] || (in->brake && in->pwm_duty < 0.5)) {
        /* every switch off (BRAKE high with PWM low, or thermal shutdown): current flows only
         * through the body diodes, which clamp the terminals to the supply (drop neglected) */
        off = 1;
        if (i0 == 0.0) {
            if (!(fabs(e) > vbat)) {
                *i_end = 0.0;
                *v_eff = e; /* open circuit: the terminals show the back-EMF */
                *i2_int = 0.0;
                return 0.0;
            }
            v = e > 0.0 ? vbat : -vbat; /* back-EMF above the supply: the diodes start to conduct */
        } else {
            v = i0 > 0.0 ? -vbat : vbat;
        }
    } else if (!in->brake) {
        v = (in->dir ? 1.0 : -1.0) * in->pwm_duty * vbat;
    } else {
        v = 0.0; /* BRAKE high with PWM high: shorted through the high-side switches */
    }
    double iss = (v - e) / rt;
    double i1 = iss + (i0 - iss) * E;
    int clamp = 0;
    if (off) {
        /* diodes block the reverse current: the current stops at zero */
        if ((i0 > 0.0 && i1 < 0.0) || (i0 < 0.0 && i1 > 0.0)) {
            i1 = 0.0;
            clamp = 1;
        }
    } else if (i1 > ilim || i1 < -ilim) {
        i1 = i1 > 0.0 ? ilim : -ilim;
        clamp = 1;
    }
    if (clamp) {
        /* the chopper (or the diodes) hold the current: the averaged voltage that brings the
         * exponential from i0 to i1 in this substep */
        iss = (i1 - i0 * E) / (1.0 - E);
        v = e + rt * iss;
    }
    double d = i0 - iss;
    double g1 = tau * (1.0 - E);
    double g2 = 0.5 * tau * (1.0 - E * E);
    *i_end = i1;
    *v_eff = v;
    double i2 = iss * iss * h + 2.0 * iss * d * g1 + d * d * g2;
    *i2_int = i2 > 0.0 ? i2 : 0.0; /* >= 0 exactly; rounding can leave -1e-16 */
    return iss + d * g1 / h;
}

/* Driver, motor current and motor-side torques of wheel i over one substep h at the motor speed
 * wm (held): writes the motor torque k_t i_mean, the friction torque (Coulomb + viscous) and the
 * gear loss, all at the motor shaft; advances the current, the driver's junction temperature and
 * flags, the averaged terminal voltage and the supply, copper and driver terms of the ledger. */
static void drive(mnp_plant_t *p, int i, const mnp_motor_input_t *min, double vbat, double wm, double h,
                  double *tm_out, double *tf_out, double *tg_out)
{
    const mnp_params_t *q = &p->params;
    double e = p->unit.motor_ke_vs_per_rad[i] * wm;
    double i1, veff, i2;
    double imean = motor_current(p, i, min, vbat, e, h, &i1, &veff, &i2);
    double tm = p->unit.motor_kt_nm_per_a[i] * imean;
    double sg = reg_sign(wm, q->friction_eps_radps);
    double tf = p->unit.motor_coulomb_nm[i] * sg + p->unit.motor_viscous_nms[i] * wm;
    double tg = (1.0 - q->gear_efficiency) * fabs(tm) * sg;
    p->energy.supply_j += veff * imean * h;
    p->energy.motor_copper_j += p->unit.motor_resistance_ohm[i] * i2;
    p->energy.driver_j += 2.0 * q->driver_switch_resistance_ohm * i2;
    /* driver junction: first-order thermal model heated by the conduction loss */
    double pd = 2.0 * q->driver_switch_resistance_ohm * i2 / h;
    double tj = p->driver_temp_c[i];
    tj += (q->driver_ambient_c + pd * q->driver_thermal_resistance_k_per_w - tj) * (h / q->driver_thermal_time_constant_s);
    p->driver_temp_c[i] = tj;
    if (tj >= q->driver_shutdown_c) {
        p->driver_shutdown[i] = 1;
    } else if (tj <= q->driver_shutdown_c - q->driver_shutdown_hysteresis_k) {
        p->driver_shutdown[i] = 0;
    }
    p->driver_thermal_flag[i] = (uint8_t)(tj >= q->driver_warning_c);
    p->motor_current_a[i] = i1;
    p->motor_voltage_v[i] += veff * h; /* averaged over the step by the caller */
    *tm_out = tm;
    *tf_out = tf;
    *tg_out = tg;
}

static void substep(mnp_plant_t *p, const mnp_inputs_t *in, double h, double t_off)
{
    const mnp_params_t *q = &p->params;
    double c = cos(p->pose.theta_rad), s = sin(p->pose.theta_rad);
    double vx = p->vx_mps, vy = p->vy_mps, w = p->omega_radps;
    double u = c * vx + s * vy; /* robot-frame velocity */
    double v = -s * vx + c * vy;
    double m = q->mass_kg;
    double wst = m * G_MPS2 / MNP_WHEELS;
    double sum_x2 = 0.0, sum_y2 = 0.0;
    for (int i = 0; i < MNP_WHEELS; ++i) {
        sum_x2 += p->wheel_x_m[i] * p->wheel_x_m[i];
        sum_y2 += p->wheel_y_m[i] * p->wheel_y_m[i];
    }
    double ktx = m * q->cg_height_m * p->body_ax_mps2 / sum_x2;
    double kty = m * q->cg_height_m * p->body_ay_mps2 / sum_y2;
    double inv_ratio = 1.0 / q->gear_ratio;

    double fx = 0.0, fy = 0.0, tz = 0.0;
    double fa[MNP_WHEELS], fb[MNP_WHEELS], w0m[MNP_WHEELS];
    for (int i = 0; i < MNP_WHEELS; ++i) {
        double xi = p->wheel_x_m[i], yi = p->wheel_y_m[i];
        /* contact point and friction under it */
        double px = p->pose.x_m + c * xi - s * yi;
        double py = p->pose.y_m + s * xi + c * yi;
        double mu = floor_mu(&p->floor, px, py);
        p->mu[i] = mu;
        /* normal load: static share + load transfer (last substep's acceleration) */
        double n = wst - ktx * xi - kty * yi;
        if (n < 0.0) {
            n = 0.0;
        }
        p->normal_load_n[i] = n;
        /* hub velocity, robot frame, and the contact's slip along a_i */
        double hx = u - w * yi, hy = v + w * xi;
        double r = p->unit.wheel_radius_m[i];
        double ww = p->motor_speed_radps[i] * inv_ratio;
        double va = p->ax[i] * hx + p->ay[i] * hy;
        double vb = p->bx[i] * hx + p->by[i] * hy;
        double sl = va - r * p->ax[i] * ww; /* d_i . a_i = cos(gamma) = ax (drive direction +x) */
        fa[i] = -mu * n * reg_sign(sl, q->slip_eps_mps);
        fb[i] = -p->unit.rolling_resistance[i] * n * reg_sign(vb, q->slip_eps_mps);
        double fxi = fa[i] * p->ax[i] + fb[i] * p->bx[i];
        double fyi = fa[i] * p->ay[i] + fb[i] * p->by[i];
        fx += fxi;
        fy += fyi;
        tz += xi * fyi - yi * fxi;
        /* motor: current (exact for held voltage and EMF), then shaft torque balance */
        double wm = p->motor_speed_radps[i];
        w0m[i] = wm;
        double tm, tf, tg;
        drive(p, i, &in->motor[i], in->battery_v, wm, h, &tm, &tf, &tg);
        double tground = -r * p->ax[i] * fa[i] * inv_ratio;
        double w1 = wm + (tm - tf - tg + tground) / p->j_motor_kgm2 * h;
        double wmid = 0.5 * (wm + w1);
        p->energy.motor_friction_j += tf * wmid * h;
        p->energy.gear_loss_j += tg * wmid * h;
        p->friction_force_n[i] = fa[i];
        p->rolling_force_n[i] = fb[i];
        /* encoder edges inside this substep (angle linear in time) */
        double th0 = p->motor_angle_rad[i];
        double th1 = th0 + wmid * h;
        p->motor_angle_rad[i] = th1;
        p->motor_speed_radps[i] = w1;
        mnp_encoder_t *en = &p->enc[i];
        int64_t cnew = (int64_t)floor(th1 * p->counts_per_rad);
        if (cnew != en->count) {
            if (q->record_edges) {
                int8_t dir = cnew > en->count ? 1 : -1;
                double t_per_rad = h / (th1 - th0); /* nonzero: the count changed */
                double rad_per_count = 1.0 / p->counts_per_rad;
                while (en->count != cnew) {
                    double thb = (double)(dir > 0 ? en->count + 1 : en->count) * rad_per_count;
                    en->count += dir;
                    if (en->edge_count < MNP_EDGE_CAPACITY) {
                        double dt_e = (thb - th0) * t_per_rad;
                        dt_e = dt_e < 0.0 ? 0.0 : (dt_e > h ? h : dt_e);
                        mnp_edge_t *ed = &en->edge[en->edge_count++];
                        ed->t_s = t_off + dt_e;
                        ed->count = en->count;
                        encoder_levels(en->count, &ed->a, &ed->b);
                        ed->step = dir;
                    } else {
                        en->edges_dropped++;
                    }
                }
            } else {
                en->count = cnew;
            }
            encoder_levels(en->count, &en->a, &en->b);
        }
    }
    /* chassis: explicit Euler for velocities, mean velocity for positions; forces rotated to the
     * field with the substep's heading */
    double fxf = c * fx - s * fy, fyf = s * fx + c * fy;
    double vx1 = vx + fxf / m * h, vy1 = vy + fyf / m * h;
    double w1 = w + tz / q->yaw_inertia_kgm2 * h;
    double vxm = 0.5 * (vx + vx1), vym = 0.5 * (vy + vy1), wm = 0.5 * (w + w1);
    /* contact work with midpoint velocities: exact counterpart of the kinetic energy change */
    double um = c * vxm + s * vym, vm = -s * vxm + c * vym;
    for (int i = 0; i < MNP_WHEELS; ++i) {
        double hx = um - wm * p->wheel_y_m[i], hy = vm + wm * p->wheel_x_m[i];
        double wwm = 0.5 * (w0m[i] + p->motor_speed_radps[i]) * inv_ratio;
        double va = p->ax[i] * hx + p->ay[i] * hy;
        double vb = p->bx[i] * hx + p->by[i] * hy;
        double sl = va - p->unit.wheel_radius_m[i] * p->ax[i] * wwm;
        p->energy.slip_j -= fa[i] * sl * h;
        p->energy.rolling_j -= fb[i] * vb * h;
    }
    p->body_ax_mps2 = (c * (vx1 - vx) + s * (vy1 - vy)) / h;
    p->body_ay_mps2 = (-s * (vx1 - vx) + c * (vy1 - vy)) / h;
    p->pose.x_m += vxm * h;
    p->pose.y_m += vym * h;
    p->pose.theta_rad += wm * h;
    p->vx_mps = vx1;
    p->vy_mps = vy1;
    p->omega_radps = w1;

    /* gyro: white rate noise of one-sided density n (variance n^2 / (2 h)), bias random walk,
     * two real poles */
    double noise = rng_normal(p) * q->gyro_noise_density_dps_rthz * sqrt(0.5 / h);
    p->gyro_bias_dps += rng_normal(p) * q->gyro_bias_drift_dps_rts * sqrt(h);
    double x = w1 * DEG_PER_RAD + p->gyro_bias_dps + noise;
    double a = p->cache_gyro_alpha;
    p->gyro_filter_dps[0] = a * p->gyro_filter_dps[0] + (1.0 - a) * x;
    p->gyro_filter_dps[1] = a * p->gyro_filter_dps[1] + (1.0 - a) * p->gyro_filter_dps[0];
    if (q->accel_enabled) {
        double sd = q->accel_noise_density_mps2_rthz * sqrt(0.5 / h);
        double b = p->cache_accel_alpha;
        double ax_in = p->body_ax_mps2 + p->unit.accel_bias_mps2[0] + sd * rng_normal_s(p->accel_rng);
        double ay_in = p->body_ay_mps2 + p->unit.accel_bias_mps2[1] + sd * rng_normal_s(p->accel_rng);
        p->accel_filter_mps2[0] = b * p->accel_filter_mps2[0] + (1.0 - b) * ax_in;
        p->accel_filter_mps2[1] = b * p->accel_filter_mps2[1] + (1.0 - b) * ay_in;
    }
}

static void update_outputs(mnp_plant_t *p)
{
    const mnp_params_t *q = &p->params;
    double c = cos(p->pose.theta_rad), s = sin(p->pose.theta_rad);
    double u = c * p->vx_mps + s * p->vy_mps, v = -s * p->vx_mps + c * p->vy_mps;
    double w = p->omega_radps;
    p->body_vx_mps = u;
    p->body_vy_mps = v;
    for (int i = 0; i < MNP_WHEELS; ++i) {
        p->wheel_angle_rad[i] = p->motor_angle_rad[i] / q->gear_ratio;
        p->wheel_speed_radps[i] = p->motor_speed_radps[i] / q->gear_ratio;
        double hx = u - w * p->wheel_y_m[i], hy = v + w * p->wheel_x_m[i];
        double va = p->ax[i] * hx + p->ay[i] * hy;
        p->slip_mps[i] = va - p->unit.wheel_radius_m[i] * p->ax[i] * p->wheel_speed_radps[i];
        p->driver_sense_a[i] = q->driver_sense_a_per_a * fabs(p->motor_current_a[i]);
    }
    p->gyro_true_radps = w;
    double lsb = p->gyro_filter_dps[1] * q->gyro_lsb_per_dps;
    double lim = q->gyro_range_dps * q->gyro_lsb_per_dps;
    p->gyro_saturated = 0;
    if (lsb > lim) {
        lsb = lim;
        p->gyro_saturated = 1;
    } else if (lsb < -lim) {
        lsb = -lim;
        p->gyro_saturated = 1;
    }
    p->gyro_rate_lsb = (int16_t)lround(lsb);
    p->gyro_rate_radps = (double)p->gyro_rate_lsb / q->gyro_lsb_per_dps / DEG_PER_RAD;
    if (q->accel_enabled) {
        for (int k = 0; k < 2; ++k) {
            double a = p->accel_filter_mps2[k];
            p->accel_mps2[k] = a > q->accel_range_mps2 ? q->accel_range_mps2 : a < -q->accel_range_mps2 ? -q->accel_range_mps2 : a;
        }
    }
    double mag = 0.0;
    for (int i = 0; i < MNP_WHEELS; ++i) {
        mag += 0.5 * q->motor_inductance_h * p->motor_current_a[i] * p->motor_current_a[i];
    }
    p->energy.magnetic_j = mag;
    p->energy.kinetic_j = kinetic_energy(p);
}

mn_status_t mnp_step(mnp_plant_t *plant, const mnp_inputs_t *inputs, double dt_s)
{
    if (plant == NULL || inputs == NULL) {
        return MN_ERR_NULL;
    }
    if (!plant->initialised) {
        return MN_ERR_STATE;
    }
    if (!isfinite(dt_s)) {
        return MN_ERR_NONFINITE;
    }
    if (!(dt_s > 0.0 && dt_s <= DT_MAX_S)) {
        return MN_ERR_RANGE;
    }
    mn_status_t st = check_inputs(inputs);
    if (st != MN_OK) {
        return st;
    }
    mnp_plant_t *p = plant;
    double n_sub = ceil(dt_s / p->params.substep_s * (1.0 - 1e-12));
    if (n_sub < 1.0) {
        n_sub = 1.0;
    }
    uint32_t n = (uint32_t)n_sub;
    double h = dt_s / n_sub;
    if (h != p->cache_h_s) {
        update_cache(p, h);
    }
    for (int i = 0; i < MNP_WHEELS; ++i) {
        p->enc[i].edge_count = 0;
        p->enc[i].edges_dropped = 0;
        p->motor_voltage_v[i] = 0.0;
    }
    for (uint32_t k = 0; k < n; ++k) {
        substep(p, inputs, h, (double)k * h);
    }
    for (int i = 0; i < MNP_WHEELS; ++i) {
        p->motor_voltage_v[i] /= dt_s;
    }
    p->t_s += dt_s;
    update_outputs(p);
    return MN_OK;
}

mn_status_t mnp_drive_substep(mnp_plant_t *plant, uint32_t wheel, const mnp_motor_input_t *input,
                              double battery_v, double motor_speed_radps, double h_s,
                              double *shaft_torque_nm)
{
    if (plant == NULL || input == NULL || shaft_torque_nm == NULL) {
        return MN_ERR_NULL;
    }
    if (!plant->initialised) {
        return MN_ERR_STATE;
    }
    if (!isfinite(battery_v) || !isfinite(motor_speed_radps) || !isfinite(h_s) || !isfinite(input->pwm_duty)) {
        return MN_ERR_NONFINITE;
    }
    if (wheel >= MNP_WHEELS || !(h_s > 0.0 && h_s <= DT_MAX_S) || !(battery_v >= 0.0 && battery_v <= BATTERY_MAX_V) ||
        !(input->pwm_duty >= 0.0 && input->pwm_duty <= 1.0) || input->dir > 1 || input->brake > 1) {
        return MN_ERR_RANGE;
    }
    mnp_plant_t *p = plant;
    if (h_s != p->cache_h_s) {
        update_cache(p, h_s);
    }
    double tm, tf, tg;
    p->motor_voltage_v[wheel] = 0.0;
    drive(p, (int)wheel, input, battery_v, motor_speed_radps, h_s, &tm, &tf, &tg);
    p->motor_voltage_v[wheel] /= h_s;
    p->motor_speed_radps[wheel] = motor_speed_radps;
    p->wheel_speed_radps[wheel] = motor_speed_radps / p->params.gear_ratio;
    p->driver_sense_a[wheel] = p->params.driver_sense_a_per_a * fabs(p->motor_current_a[wheel]);
    *shaft_torque_nm = tm - tf - tg;
    return MN_OK;
}
