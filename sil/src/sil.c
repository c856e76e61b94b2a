/*
 * sil.c - the SIL runner (mecanav/sil.h, docs/sil.md): scheduler, master and slave boards.
 *
 * One position tick = rpm_per_pos RPM ticks; one RPM tick = ticks_per_rpm plant ticks. In each
 * RPM tick: the slaves run (receive setpoints, latch counts, PID, PWM pins), the master runs when
 * its tick is due (gyro sample, receive counts, odometry, controller, send), then the plant
 * advances over the RPM period in plant_hz substeps with the pins held (the pins only change at
 * slave ticks, so this is the same as stepping it at plant_hz one tick at a time).
 */
#include <math.h>
#include <string.h>

#include "mecanav/posctl_ref.h"
#include "mecanav/sil.h"
#include "mecanav/tuning.h"
#include "sil_wire.h"

#define TWO_PI 6.283185307179586
#define HALF_TURN 3.141592653589793
#define RADPS_TO_RPM (60.0 / TWO_PI)

/* Slave s drives motors 0 and 1 = these wheels (slave 0: left side, slave 1: right side). */
static const uint8_t slave_wheel[MNS_SLAVE_COUNT][2] = {{MN_WHEEL_FL, MN_WHEEL_RL}, {MN_WHEEL_FR, MN_WHEEL_RR}};

static int finite(double x) { return isfinite(x); }

static double wrap(double a)
{
    a = fmod(a + HALF_TURN, TWO_PI);
    if (a < 0) {
        a += TWO_PI;
    }
    return a - HALF_TURN;
}

static double clamp(double x, double lo, double hi) { return x < lo ? lo : (x > hi ? hi : x); }

/* Wheel speed at duty 1 without load, nominal motor (rad/s of the wheel). */
static double wheel_free_speed(const mnp_params_t *p)
{
    return p->motor_no_load_speed_rpm / RADPS_TO_RPM / p->gear_ratio;
}

/* Wheel rad/s per x4 count. */
static double rad_per_count(const mnp_params_t *p)
{
    return TWO_PI / (4.0 * (double)p->encoder_cpr * p->gear_ratio);
}

/* The nominal DC motor model at steady state: terminal voltage for a wheel speed with the
 * no-load current as the only load, through the driver's two switches; as a duty of the supply. */
static double nominal_duty(const mnp_params_t *p, double wheel_radps)
{
    double w_motor = wheel_radps * p->gear_ratio;
    double kv_radps_per_v = p->motor_kv_rpm_per_v / RADPS_TO_RPM;
    double r_total = p->motor_resistance_ohm + 2.0 * p->driver_switch_resistance_ohm;
    double v = w_motor / kv_radps_per_v;
    if (wheel_radps != 0.0) {
        v += (wheel_radps > 0 ? 1.0 : -1.0) * p->motor_no_load_current_a * r_total;
    }
    return clamp(v / p->driver_supply_v, -1.0, 1.0);
}

/* The single loop's gains for its rate fs (docs/sil.md): the loop sees counts one tick old and
 * holds its duty for a tick, so its gains shrink with the rate below ~70 Hz; tuned by sweeping a
 * 1.5 m/s straight run at 10..100 Hz (rms path error + final error over two seeds). */
static void single_gains_for_rate(mns_gains_t *g, uint32_t position_hz)
{
    double fs = (double)position_hz;
    double k = fmin(MN_TUNE_SIL_SINGLE_K_MAX_PER_S, MN_TUNE_SIL_SINGLE_K_PER_HZ * fs);
    g->single_k_pos_per_s = k;
    g->single_k_cross_per_s = k;
    g->single_k_heading_per_s = k;
    g->rpm_single.ki = fmin(MN_TUNE_SIL_SINGLE_KI_MAX, MN_TUNE_SIL_SINGLE_KI_PER_HZ * fs);
}

mn_status_t mns_single_gains_for_rate(mns_gains_t *gains, uint32_t position_hz)
{
    if (gains == NULL) {
        return MN_ERR_NULL;
    }
    if (position_hz == 0) {
        return MN_ERR_RANGE;
    }
    single_gains_for_rate(gains, position_hz);
    return MN_OK;
}

mn_status_t mns_config_default(mns_config_t *cfg)
{
    if (cfg == NULL) {
        return MN_ERR_NULL;
    }
    memset(cfg, 0, sizeof *cfg);
    cfg->mode = MNS_MODE_NESTED;
    cfg->position_hz = MN_TUNE_MASTER_POSITION_HZ;
    cfg->rpm_hz = MN_TUNE_MASTER_RPM_HZ;
    cfg->plant_hz = 10000;
    cfg->uart_baud = MN_TUNE_MASTER_SLAVE_BAUD;
    cfg->duration_s = 20.0;
    cfg->settle_s = 0.5;
    cfg->seed = 1;
    cfg->n_waypoints = 1;
    cfg->waypoints[0][0] = 1.0;
    cfg->v_max_mps = 0.5;
    cfg->a_max_mps2 = 1.0;
    cfg->omega_max_radps = 2.0;
    cfg->alpha_max_radps2 = 4.0;
    cfg->tolerance_m = MN_TUNE_POSITION_LOOP_POS_TOL_M;
    cfg->heading_tolerance_rad = MN_TUNE_POSITION_LOOP_HEADING_TOL_RAD;
    cfg->gyro_noise_scale = 1.0;
    cfg->gyro_bias_scale = 1.0;
    cfg->spread_scale = 1.0;
    cfg->gyro_cal_s = MN_TUNE_MASTER_GYRO_CALIBRATION_S;
    cfg->fixed_point = false;
    mn_status_t st = mnp_params_default(&cfg->plant);
    if (st != MN_OK) {
        return st;
    }
    st = mnp_floor_init(&cfg->floor, cfg->plant.floor_mu);
    if (st != MN_OK) {
        return st;
    }
    /* Wheel-speed PI with feedforward, duty out: the slaves' (robots/controller.toml, tuning:
     * docs/sil.md). The plant from duty to wheel speed is about K = 53 rad/s per unit duty with a
     * mechanical time constant ~0.15 s. */
    double w_free = wheel_free_speed(&cfg->plant);
    mn_pid_config_t *n = &cfg->gains.rpm_nested;
    n->kp = MN_TUNE_WHEEL_LOOP_KP;
    n->ki = MN_TUNE_WHEEL_LOOP_KI;
    n->kd = MN_TUNE_WHEEL_LOOP_KD;
    n->kff = MN_TUNE_WHEEL_LOOP_KFF_FREE_SPEED_SHARE / w_free;
    n->kfriction = 0.0;
    n->friction_deadband_radps = 0.0;
    n->d_filter_tau_s = 0.0;
    n->integral_max = MN_TUNE_WHEEL_LOOP_INTEGRAL_MAX;
    n->out_min = -MN_TUNE_WHEEL_LOOP_OUT_MAX;
    n->out_max = MN_TUNE_WHEEL_LOOP_OUT_MAX;
    n->slew_per_s = MN_TUNE_WHEEL_LOOP_SLEW_PER_S;
    cfg->gains.rpm_single = *n;
    cfg->gains.rpm_single.kp = MN_TUNE_SIL_SINGLE_KP;
    cfg->gains.rpm_single.slew_per_s = MN_TUNE_SIL_SINGLE_SLEW_PER_S;
    cfg->gains.k_pos_per_s = MN_TUNE_POSITION_LOOP_K_POS_PER_S;
    cfg->gains.k_cross_per_s = MN_TUNE_POSITION_LOOP_K_CROSS_PER_S;
    cfg->gains.k_heading_per_s = MN_TUNE_POSITION_LOOP_K_HEADING_PER_S;
    cfg->gains.single_auto = 1;
    single_gains_for_rate(&cfg->gains, cfg->position_hz);
    cfg->gains.corner_max_rad = MN_TUNE_POSITION_LOOP_CORNER_MAX_RAD;
    cfg->gains.wheel_max_radps = MN_TUNE_POSITION_LOOP_WHEEL_MAX_RADPS;
    cfg->gains.open_speed_margin = MN_TUNE_SIL_OPEN_SPEED_MARGIN;
    mns_traction_t *tr = &cfg->traction;
    tr->enabled = false;
    tr->slip_margin = MN_TUNE_TRACTION_SLIP_MARGIN;
    tr->grip_use = MN_TUNE_TRACTION_GRIP_USE;
    tr->release_per_s = MN_TUNE_TRACTION_RELEASE_PER_S;
    tr->min_torque_duty = MN_TUNE_TRACTION_MIN_TORQUE_DUTY;
    tr->backoff = MN_TUNE_TRACTION_BACKOFF;
    tr->recover_mps2_per_s = MN_TUNE_TRACTION_RECOVER_MPS2_PER_S;
    tr->hold_s = MN_TUNE_TRACTION_HOLD_S;
    tr->a_min_mps2 = MN_TUNE_TRACTION_A_MIN_MPS2;
    return MN_OK;
}

/* The slaves' traction loop in the firmware's units: speed = x4 counts per RPM tick x 16 (at
 * 1 kHz the slave firmware's 1/8 of an x2 count per 4 ms), duty in PWM counts (1/800). */
#define SIL_DUTY_LSB (1.0 / 800.0)
#define SIL_SPEED_SUBUNITS 16 /* x4 counts per 1 ms tick x 16 = the slave firmware's speed unit (x2, 4 ms, 1/8) */

static mn_status_t traction_config(const mns_config_t *c, mn_trc_config_t *tc)
{
    const mnp_params_t *p = &c->plant;
    const mn_trc_robot_t rb = {
        .mass_kg = (mn_real_t)p->mass_kg,
        .wheel_radius_m = (mn_real_t)p->wheel_radius_m,
        .wheel_inertia_kgm2 = (mn_real_t)p->wheel_inertia_kgm2,
        .rotor_inertia_kgm2 = (mn_real_t)p->motor_rotor_inertia_kgm2,
        .gear_inertia_kgm2 = (mn_real_t)p->gear_inertia_kgm2,
        .gear_ratio = (mn_real_t)p->gear_ratio,
        .gear_efficiency = (mn_real_t)p->gear_efficiency,
        .kt_nm_per_a = (mn_real_t)p->motor_kt_nm_per_a,
        .kv_rpm_per_v = (mn_real_t)p->motor_kv_rpm_per_v,
        .motor_resistance_ohm = (mn_real_t)p->motor_resistance_ohm,
        .switch_resistance_ohm = (mn_real_t)p->driver_switch_resistance_ohm,
        .supply_v = (mn_real_t)p->driver_supply_v,
        .current_limit_a = (mn_real_t)p->driver_current_limit_a,
        .no_load_current_a = (mn_real_t)p->motor_no_load_current_a,
        .rolling_resistance = (mn_real_t)p->rolling_resistance,
    };
    memset(tc, 0, sizeof *tc);
    mn_status_t st = mn_trc_config_robot(tc, &rb);
    if (st != MN_OK) {
        return st;
    }
    const mns_traction_t *t = &c->traction;
    tc->slip_margin = (mn_real_t)t->slip_margin;
    tc->grip_use = (mn_real_t)t->grip_use;
    tc->release_per_s = (mn_real_t)t->release_per_s;
    tc->min_torque_duty = (mn_real_t)t->min_torque_duty;
    tc->speed_lsb_radps = (mn_real_t)(rad_per_count(p) * (double)c->rpm_hz / SIL_SPEED_SUBUNITS);
    tc->duty_lsb = (mn_real_t)SIL_DUTY_LSB;
    tc->dt_s = (mn_real_t)(1.0 / (double)c->rpm_hz);
    return mn_trc_check_config(tc);
}

uint32_t mns_max_records(const mns_config_t *cfg)
{
    if (cfg == NULL || !(cfg->duration_s > 0) || cfg->position_hz == 0) {
        return 0;
    }
    return (uint32_t)floor(cfg->duration_s * (double)cfg->position_hz + 1e-9) + 1u;
}

static mn_status_t check_config(const mns_config_t *c)
{
    if (c->mode >= MNS_MODE_COUNT) {
        return MN_ERR_RANGE;
    }
    if (c->position_hz == 0 || c->rpm_hz == 0 || c->plant_hz == 0 || c->uart_baud == 0) {
        return MN_ERR_RANGE;
    }
    if (c->rpm_hz % c->position_hz != 0 || c->plant_hz % c->rpm_hz != 0) {
        return MN_ERR_RANGE;
    }
    const double reals[] = {c->duration_s, c->settle_s, c->start_pose[0], c->start_pose[1], c->start_pose[2],
                            c->v_max_mps, c->a_max_mps2, c->omega_max_radps, c->alpha_max_radps2,
                            c->tolerance_m, c->heading_tolerance_rad, c->gyro_noise_scale,
                            c->gyro_bias_scale, c->spread_scale, c->gyro_cal_s, c->gains.k_pos_per_s, c->gains.k_cross_per_s,
                            c->gains.k_heading_per_s, c->gains.single_k_pos_per_s,
                            c->gains.single_k_cross_per_s, c->gains.single_k_heading_per_s, c->gains.corner_max_rad, c->gains.wheel_max_radps, c->gains.open_speed_margin};
    for (size_t i = 0; i < sizeof reals / sizeof reals[0]; i++) {
        if (!finite(reals[i])) {
            return MN_ERR_NONFINITE;
        }
    }
    if (!(c->duration_s > 0) || c->settle_s < 0 || c->gyro_noise_scale < 0 || c->gyro_bias_scale < 0 ||
        c->spread_scale < 0 || c->gyro_cal_s < 0 || c->gyro_cal_s > 60 || !(c->gains.open_speed_margin > 0) ||
        !(c->gains.wheel_max_radps > 0)) {
        return MN_ERR_RANGE;
    }
    if (c->traction.enabled && (c->fixed_point || c->mode == MNS_MODE_OPEN || c->mode == MNS_MODE_SINGLE)) {
        return MN_ERR_RANGE; /* the slaves' wheel loops and the float controller only */
    }
    if (c->n_waypoints < 1 || c->n_waypoints > MNS_MAX_WAYPOINTS || c->n_waypoints > MN_POSCTL_MAX_WAYPOINTS) {
        return MN_ERR_RANGE;
    }
    for (uint32_t i = 0; i < c->n_waypoints; i++) {
        for (int k = 0; k < 3; k++) {
            if (!finite(c->waypoints[i][k])) {
                return MN_ERR_NONFINITE;
            }
        }
    }
    return MN_OK;
}

/* Plan the open loop: per route segment one constant field velocity for the nominal time
 * (length / v_max, or the turn / omega_max when longer), converted once to wheel speeds with the
 * heading planned for the middle of the segment, then to duties with the nominal motor model. */
static void plan_open_loop(mns_sim_t *sim)
{
    mns_master_t *m = &sim->master;
    const mns_config_t *c = &sim->cfg;
    double px = c->start_pose[0], py = c->start_pose[1], pth = c->start_pose[2];
    double t = 0;
    for (uint32_t k = 0; k < c->n_waypoints; k++) {
        double dx = c->waypoints[k][0] - px, dy = c->waypoints[k][1] - py;
        double dth = wrap(c->waypoints[k][2] - pth);
        double len = hypot(dx, dy);
        double T = fmax(len / c->v_max_mps, fabs(dth) / c->omega_max_radps);
        for (int w = 0; w < MN_WHEEL_COUNT; w++) {
            m->open_duty[k][w] = 0;
        }
        if (T > 0) {
            double th_mid = pth + 0.5 * dth;
            double vfx = dx / T, vfy = dy / T;
            mn_chassis_speeds_t cs = {cos(th_mid) * vfx + sin(th_mid) * vfy, -sin(th_mid) * vfx + cos(th_mid) * vfy,
                                      dth / T};
            mn_wheel_speeds_t ws;
            if (mn_kin_inverse(&m->kin, &cs, &ws) == MN_OK) {
                for (int w = 0; w < MN_WHEEL_COUNT; w++) {
                    m->open_duty[k][w] = clamp(c->gains.open_speed_margin * nominal_duty(&c->plant, ws.w_radps[w]),
                                               -1.0, 1.0);
                }
            }
        }
        t += T;
        m->open_segment_end_s[k] = t;
        px = c->waypoints[k][0];
        py = c->waypoints[k][1];
        pth = c->waypoints[k][2];
    }
    sim->open_end_s = t;
}

mn_status_t mns_init(mns_sim_t *sim, const mns_config_t *cfg)
{
    if (sim == NULL || cfg == NULL) {
        return MN_ERR_NULL;
    }
    mn_status_t st = check_config(cfg);
    if (st != MN_OK) {
        sim->finished = true;
        return st;
    }
    memset(sim, 0, sizeof *sim);
    sim->finished = true; /* until everything below succeeded */
    sim->cfg = *cfg;
    const mns_config_t *c = &sim->cfg;
    sim->ticks_per_rpm = c->plant_hz / c->rpm_hz;
    sim->rpm_per_pos = c->rpm_hz / c->position_hz;

    /* Plant: the scenario's sensor and spread factors; its substep is the SIL's plant tick
     * 1/plant_hz (replacing the robot's sim.substep_s), made a hair longer so that
     * ceil(rpm period / substep) is exactly ticks_per_rpm despite rounding. */
    mnp_params_t p = c->plant;
    p.gyro_noise_density_dps_rthz *= c->gyro_noise_scale;
    p.gyro_bias_sigma_dps *= c->gyro_bias_scale;
    p.gyro_bias_drift_dps_rts *= c->gyro_bias_scale;
    p.spread_wheel_radius *= c->spread_scale;
    p.spread_motor_constants *= c->spread_scale;
    p.spread_friction *= c->spread_scale;
    double h = 1.0 / (double)c->plant_hz;
    p.substep_s = h * (1.0 + 1e-9);
    mnp_pose_t pose0 = {c->start_pose[0], c->start_pose[1], c->start_pose[2]};
    st = mnp_init(&sim->plant, &p, &c->floor, c->seed, &pose0);
    if (st != MN_OK) {
        return st;
    }
    st = mnp_inputs_idle(&sim->inputs, c->plant.driver_supply_v);
    if (st != MN_OK) {
        return st;
    }

    /* Start-up: the robot stands still with the bridges idle while the master averages the gyro
     * at its loop rate (what the firmware does before it accepts a route); the log starts after. */
    uint32_t n_cal = (uint32_t)floor(c->gyro_cal_s * (double)c->position_hz + 0.5);
    double gyro_sum = 0, accel_sum[2] = {0, 0};
    for (uint32_t i = 0; i < n_cal; i++) {
        st = mnp_step(&sim->plant, &sim->inputs, 1.0 / (double)c->position_hz);
        if (st != MN_OK) {
            return st;
        }
        gyro_sum += sim->plant.gyro_rate_radps;
        accel_sum[0] += sim->plant.accel_mps2[0];
        accel_sum[1] += sim->plant.accel_mps2[1];
    }
    sim->master.gyro_bias_radps = n_cal > 0 ? gyro_sum / (double)n_cal : 0.0;
    /* the accelerometer zeroed at rest over the same time (the plant has no tilt: see fused.md) */
    sim->master.accel_bias_mps2[0] = n_cal > 0 ? accel_sum[0] / (double)n_cal : 0.0;
    sim->master.accel_bias_mps2[1] = n_cal > 0 ? accel_sum[1] / (double)n_cal : 0.0;

    /* Master: kinematics of the nominal robot (what the firmware knows), odometry, controller. */
    mns_master_t *m = &sim->master;
    mn_wheel_geom_t geom[MN_WHEEL_COUNT];
    const double sx[MN_WHEEL_COUNT] = {1, 1, -1, -1}, sy[MN_WHEEL_COUNT] = {1, -1, 1, -1};
    for (int w = 0; w < MN_WHEEL_COUNT; w++) {
        geom[w].x_m = (mn_real_t)(sx[w] * c->plant.lx_m);
        geom[w].y_m = (mn_real_t)(sy[w] * c->plant.ly_m);
        geom[w].drive_angle_rad = 0;
        geom[w].roller_angle_rad = (mn_real_t)c->plant.roller_angle_rad[w];
        geom[w].radius_m = (mn_real_t)c->plant.wheel_radius_m;
    }
    st = mn_kin_init(&m->kin, geom);
    if (st != MN_OK) {
        return st;
    }
    mn_odom_config_t oc;
    st = mn_odom_config_default(&oc);
    if (st != MN_OK) {
        return st;
    }
    oc.mode = (uint8_t)(c->mode == MNS_MODE_NESTED_SLIP_PAPER ? MN_ODOM_PAPER_TRIPLET
                        : c->mode == MNS_MODE_NESTED_SLIP || c->mode == MNS_MODE_NESTED_FUSED ? MN_ODOM_SLIP_ID
                                                              : MN_ODOM_LSQ_GYRO);
    oc.encoder.counts_per_turn = (int32_t)c->plant.encoder_cpr;
    oc.encoder.decoding = 4;
    oc.encoder.gear_ratio = (mn_real_t)c->plant.gear_ratio;
    oc.slip.wheel_free_speed_radps = (mn_real_t)wheel_free_speed(&c->plant);
    int32_t zero[MN_WHEEL_COUNT] = {0, 0, 0, 0};
    mn_pose2d_t est0 = {(mn_real_t)c->start_pose[0], (mn_real_t)c->start_pose[1], (mn_real_t)c->start_pose[2]};
    st = mn_odom_init(&m->odom, &m->kin, &oc, zero, &est0);
    if (st != MN_OK) {
        return st;
    }
    /* the fused estimator beside it, with the sensors' figures of the robot file */
    mn_fused_config_t fc;
    st = mn_fused_config_default(&fc);
    if (st != MN_OK) {
        return st;
    }
    fc.odom = oc;
    fc.gyro_noise_radps_rthz = (mn_real_t)(c->plant.gyro_noise_density_dps_rthz * (3.14159265358979323846 / 180.0));
    fc.gyro_bias_walk_radps_rts = (mn_real_t)(c->plant.gyro_bias_drift_dps_rts * (3.14159265358979323846 / 180.0));
    if (c->plant.accel_enabled) {
        fc.accel_noise_mps2_rthz = (mn_real_t)c->plant.accel_noise_density_mps2_rthz;
    }
    st = mn_fused_init(&m->fused, &m->kin, &fc, zero, &est0);
    if (st != MN_OK) {
        return st;
    }
    m->fused_ok = true;
    if (c->fixed_point) {
        st = mn_odomq_init(&m->odomq, &m->kin, &oc, zero, &est0, (mn_real_t)(1.0 / (double)c->position_hz));
        if (st != MN_OK) {
            return st; /* e.g. a layout the twin cannot do exactly (odometry_q.h) */
        }
    }
    const bool single = c->mode == MNS_MODE_SINGLE;
    if (single && c->gains.single_auto) {
        single_gains_for_rate(&sim->cfg.gains, c->position_hz);
    }
    mn_posctl_config_t pc = {
        .vmax_mps = (mn_real_t)c->v_max_mps,
        .amax_mps2 = (mn_real_t)c->a_max_mps2,
        .omega_max_radps = (mn_real_t)c->omega_max_radps,
        .alpha_max_radps2 = (mn_real_t)c->alpha_max_radps2,
        .k_pos_per_s = (mn_real_t)(single ? c->gains.single_k_pos_per_s : c->gains.k_pos_per_s),
        .k_cross_per_s = (mn_real_t)(single ? c->gains.single_k_cross_per_s : c->gains.k_cross_per_s),
        .k_heading_per_s = (mn_real_t)(single ? c->gains.single_k_heading_per_s : c->gains.k_heading_per_s),
        .pos_tol_m = (mn_real_t)c->tolerance_m,
        .heading_tol_rad = (mn_real_t)c->heading_tolerance_rad,
        .corner_max_rad = (mn_real_t)c->gains.corner_max_rad,
        /* headroom for the RPM loops: below the free wheel speed (robots/controller.toml) */
        .wheel_max_radps = (mn_real_t)c->gains.wheel_max_radps,
    };
    st = mn_posctl_init(&m->posctl, &pc, &m->kin);
    if (st != MN_OK) {
        return st;
    }
    if (c->fixed_point) {
        st = mn_posctlq_init(&m->posctlq, &pc, &m->kin, (mn_real_t)(1.0 / (double)c->position_hz));
        if (st != MN_OK) {
            return st;
        }
    }
    mn_pose2d_t wps[MNS_MAX_WAYPOINTS];
    for (uint32_t i = 0; i < c->n_waypoints; i++) {
        wps[i].x_m = (mn_real_t)c->waypoints[i][0];
        wps[i].y_m = (mn_real_t)c->waypoints[i][1];
        wps[i].theta_rad = (mn_real_t)c->waypoints[i][2];
    }
    st = mn_posctl_set_path(&m->posctl, &est0, wps, (uint8_t)c->n_waypoints);
    if (st != MN_OK) {
        return st;
    }
    if (c->fixed_point) {
        st = mn_posctlq_set_path(&m->posctlq, &est0, wps, (uint8_t)c->n_waypoints);
        if (st != MN_OK) {
            return st;
        }
    }
    for (int w = 0; w < MN_WHEEL_COUNT; w++) {
        st = mn_pid_init(&m->pid[w], &c->gains.rpm_single);
        if (st != MN_OK) {
            return st;
        }
    }
    m->ref[0] = c->start_pose[0];
    m->ref[1] = c->start_pose[1];
    m->ref[2] = c->waypoints[0][2];
    mn_trc_config_t tcfg;
    if (c->traction.enabled) {
        st = traction_config(c, &tcfg);
        if (st != MN_OK) {
            return st;
        }
        const mn_grip_config_t gc = {
            .a_max_mps2 = (mn_real_t)c->a_max_mps2,
            .a_min_mps2 = (mn_real_t)fmin(c->traction.a_min_mps2, c->a_max_mps2),
            .backoff = (mn_real_t)c->traction.backoff,
            .recover_mps2_per_s = (mn_real_t)c->traction.recover_mps2_per_s,
            .hold_s = (mn_real_t)c->traction.hold_s,
        };
        if ((st = mn_grip_init(&m->grip, &gc)) != MN_OK ||
            (st = mn_posctl_set_grip(&m->posctl, true, m->grip.a_grip_mps2, (mn_real_t)c->traction.backoff)) != MN_OK) {
            return st;
        }
    }

    /* Slaves and links. */
    for (int s = 0; s < MNS_SLAVE_COUNT; s++) {
        mns_slave_t *sl = &sim->slave[s];
        for (int k = 0; k < 2; k++) {
            sl->wheel[k] = slave_wheel[s][k];
            st = mn_pid_init(&sl->pid[k], &c->gains.rpm_nested);
            if (st != MN_OK) {
                return st;
            }
            if (c->traction.enabled && (st = mn_trc_init(&sl->trc[k], &tcfg)) != MN_OK) {
                return st;
            }
        }
        sl->cmd_mode = (c->mode == MNS_MODE_OPEN || c->mode == MNS_MODE_SINGLE) ? MNS_CMD_DUTY : MNS_CMD_SPEED;
        if ((st = mns_uart_init(&sim->down[s], c->uart_baud, c->plant_hz)) != MN_OK ||
            (st = mns_uart_init(&sim->up[s], c->uart_baud, c->plant_hz)) != MN_OK ||
            (st = mn_proto_decoder_init(&sl->dec)) != MN_OK || (st = mn_proto_decoder_init(&m->dec[s])) != MN_OK) {
            return st;
        }
    }
    if (c->mode == MNS_MODE_OPEN) {
        plan_open_loop(sim);
    }
    sim->arrived_since_s = -1.0;
    sim->finished = false;
    return MN_OK;
}

/* ---- slaves ------------------------------------------------------------------------------- */

static void slave_tick(mns_sim_t *sim, int s, double dt_s)
{
    mns_slave_t *sl = &sim->slave[s];
    uint8_t buf[MNS_FRAME_MAX_BYTES];
    uint16_t len;
    while (mns_uart_receive(&sim->down[s], sim->tick, buf, sizeof buf, &len)) {
        mns_msg_setpoint_t msg;
        if (mns_wire_decode_setpoint(&sl->dec, buf, len, &msg) != MN_OK) {
            sl->frames_bad++;
            continue;
        }
        sl->frames_ok++;
        if (msg.cmd_mode == MNS_CMD_SPEED && sl->cmd_mode != MNS_CMD_SPEED) {
            for (int k = 0; k < 2; k++) {
                (void)mn_pid_reset(&sl->pid[k], (mn_real_t)sl->duty[k]);
                if (sim->cfg.traction.enabled) {
                    (void)mn_trc_reset(&sl->trc[k], (int16_t)lround(clamp(sl->duty[k], -1.0, 1.0) / SIL_DUTY_LSB));
                }
            }
        }
        sl->cmd_mode = msg.cmd_mode;
        sl->ack_seq = msg.seq;
        for (int k = 0; k < 2; k++) {
            if (msg.cmd_mode == MNS_CMD_SPEED) {
                sl->setpoint_radps[k] = msg.value[k];
            } else {
                sl->duty_cmd[k] = msg.value[k];
            }
        }
        sl->reply_due = true;
    }
    const double rpc = rad_per_count(&sim->cfg.plant);
    for (int k = 0; k < 2; k++) {
        int w = sl->wheel[k];
        sl->prev[k] = sl->latched[k];
        sl->latched[k] = (int32_t)(uint32_t)(uint64_t)sim->plant.enc[w].count; /* the 32-bit counter */
        int32_t d = (int32_t)((uint32_t)sl->latched[k] - (uint32_t)sl->prev[k]);
        sl->meas_radps[k] = (double)d * rpc / dt_s;
        double u = 0;
        switch (sl->cmd_mode) {
        case MNS_CMD_SPEED: {
            mn_real_t out = (mn_real_t)sl->duty[k];
            const mn_pid_t before = sl->pid[k];
            if (mn_pid_step(&sl->pid[k], (mn_real_t)sl->setpoint_radps[k], (mn_real_t)sl->meas_radps[k],
                            (mn_real_t)dt_s, &out) == MN_OK) {
                u = out;
            }
            if (sim->cfg.traction.enabled) {
                /* the slave's integer loop: duty in PWM counts, speed in counts per tick */
                const int16_t req = (int16_t)lround(clamp(u, -1.0, 1.0) / SIL_DUTY_LSB);
                const int16_t lim =
                    mn_trc_step(&sl->trc[k], req, (int16_t)clamp((double)d * SIL_SPEED_SUBUNITS, -32767, 32767));
                sl->trc_events |= sl->trc[k].slip;
                if (lim != req) {
                    /* capped: the PID keeps its integral (no wind-up), its slew follows the cap */
                    u = (double)lim * SIL_DUTY_LSB;
                    sl->pid[k] = before;
                    sl->pid[k].output = (mn_real_t)u;
                    sl->pid[k].meas_prev_radps = (mn_real_t)sl->meas_radps[k];
                    sl->pid[k].have_prev = true;
                }
            }
            break;
        }
        case MNS_CMD_DUTY:
            u = clamp(sl->duty_cmd[k], -1.0, 1.0);
            break;
        default:
            u = 0;
            break;
        }
        sl->duty[k] = u;
        mnp_motor_input_t *in = &sim->inputs.motor[w];
        if (sl->cmd_mode == MNS_CMD_BRAKE) {
            in->pwm_duty = 1.0;
            in->dir = 1;
            in->brake = 1;
        } else {
            in->pwm_duty = fabs(u);
            in->dir = (uint8_t)(u >= 0 ? 1 : 0);
            in->brake = 0;
        }
    }
    if (sl->reply_due) {
        mns_msg_status_t msg = {.seq = sl->seq++, .ack_seq = sl->ack_seq,
                                .faults = (uint8_t)(sl->trc_events ? MN_FAULT_SLIP : 0)};
        for (int k = 0; k < 2; k++) {
            msg.counts[k] = sl->latched[k];
            msg.meas_radps[k] = sl->meas_radps[k];
            msg.duty[k] = sl->duty[k];
        }
        if (mns_wire_encode_status(&msg, buf, sizeof buf, &len) == MN_OK) {
            (void)mns_uart_send(&sim->up[s], sim->tick, buf, len);
        }
        sl->reply_due = false;
        sl->trc_events = 0;
    }
}

/* ---- master ------------------------------------------------------------------------------- */

static void master_send(mns_sim_t *sim, uint8_t cmd_mode, const double value[MN_WHEEL_COUNT])
{
    mns_master_t *m = &sim->master;
    for (int s = 0; s < MNS_SLAVE_COUNT; s++) {
        mns_msg_setpoint_t msg = {.seq = m->seq, .cmd_mode = cmd_mode};
        msg.value[0] = value[slave_wheel[s][0]];
        msg.value[1] = value[slave_wheel[s][1]];
        uint8_t buf[MNS_FRAME_MAX_BYTES];
        uint16_t len;
        if (mns_wire_encode_setpoint(&msg, buf, sizeof buf, &len) == MN_OK) {
            (void)mns_uart_send(&sim->down[s], sim->tick, buf, len);
        }
    }
    m->seq++;
}

/* Reference for the log: the point of the current segment at the estimate's along-track
 * position, with the heading of the segment's end. */
static void master_reference(mns_sim_t *sim)
{
    mns_master_t *m = &sim->master;
    mn_pose2d_t ref; /* the core's definition, as the firmware's MASTER_REFERENCE (posctl_ref.h) */
    const mn_status_t st = sim->cfg.fixed_point ? mn_posctlq_reference(&m->posctlq, &m->outq, &ref)
                                                : mn_posctl_reference(&m->posctl, &m->out, &ref);
    if (st == MN_OK) {
        m->ref[0] = ref.x_m;
        m->ref[1] = ref.y_m;
        m->ref[2] = ref.theta_rad;
    }
}

/* Traction control on the master: the slaves' slip reports -> grip estimate -> the limits. */
static mn_status_t grip_tick(mns_master_t *m, const mn_pose2d_t *pose, double backoff, double dt_s)
{
    const uint16_t episodes = m->grip.episodes;
    mn_status_t st = mn_grip_update(&m->grip, m->slip_reported, m->report.chassis.vx_mps, m->report.chassis.vy_mps,
                                    (mn_real_t)dt_s);
    m->slip_reported = false;
    if (st == MN_OK && m->grip.episodes != episodes) {
        /* a new slip episode: the command comes back to the speed the odometry measures */
        const double c = cos(pose->theta_rad), s = sin(pose->theta_rad);
        const double vx = m->report.chassis.vx_mps, vy = m->report.chassis.vy_mps;
        st = mn_posctl_rewind(&m->posctl, (mn_real_t)(c * vx - s * vy), (mn_real_t)(s * vx + c * vy));
    }
    return st == MN_OK ? mn_posctl_set_grip(&m->posctl, true, m->grip.a_grip_mps2, (mn_real_t)backoff) : st;
}

static void master_tick(mns_sim_t *sim, double dt_s)
{
    mns_master_t *m = &sim->master;
    const mns_config_t *c = &sim->cfg;
    uint8_t buf[MNS_FRAME_MAX_BYTES];
    uint16_t len;
    for (int s = 0; s < MNS_SLAVE_COUNT; s++) {
        while (mns_uart_receive(&sim->up[s], sim->tick, buf, sizeof buf, &len)) {
            mns_msg_status_t msg;
            if (mns_wire_decode_status(&m->dec[s], buf, len, &msg) != MN_OK) {
                m->frames_bad++;
                continue;
            }
            m->frames_ok++;
            for (int k = 0; k < 2; k++) {
                int w = slave_wheel[s][k];
                m->counts[w] = msg.counts[k];
                m->slave_meas_radps[w] = msg.meas_radps[k];
                m->slave_duty[w] = msg.duty[k];
            }
            m->fresh_mask |= (uint8_t)(1u << s);
            if (msg.faults & MN_FAULT_SLIP) {
                m->slip_reported = true;
            }
        }
    }
    /* ADXRS450 over SPI: the plant's reading is the chip's 16-bit rate word, LSB-quantised. */
    m->gyro_radps = sim->plant.gyro_rate_radps - m->gyro_bias_radps;
    m->odom_dt_s += dt_s;
    bool updated = false;
    /* float: when both slaves have reported since the last update (dt = the time since);
     * fixed: the firmware's loop, every tick with the latest counts */
    if (c->fixed_point || m->fresh_mask == (1u << MNS_SLAVE_COUNT) - 1u) {
        mn_odom_input_t in;
        memset(&in, 0, sizeof in);
        for (int w = 0; w < MN_WHEEL_COUNT; w++) {
            in.counts[w] = m->counts[w];
            in.setpoint_radps[w] = (mn_real_t)m->setpoint_radps[w];
            in.motor_cmd[w] = (mn_real_t)clamp(m->slave_duty[w], -1.0, 1.0);
        }
        in.gyro_rate_radps = (mn_real_t)m->gyro_radps;
        in.gyro_valid = true;
        in.setpoint_valid = c->mode != MNS_MODE_OPEN;
        in.motor_cmd_valid = true;
        if (c->fixed_point) {
            /* the same input with the gyro and the setpoints in 2^-16 rad/s */
            mn_odomq_input_t iq;
            memcpy(iq.counts, in.counts, sizeof iq.counts);
            for (int w = 0; w < MN_WHEEL_COUNT; w++) {
                iq.setpoint_q16radps[w] = (int32_t)lround(clamp(m->setpoint_radps[w], -30000.0, 30000.0) * 65536.0);
            }
            for (int w = 0; w < MN_WHEEL_COUNT; w++) {
                iq.motor_cmd_q15[w] = mn_q_duty_q15(in.motor_cmd[w]);
            }
            iq.gyro_q16radps = (int32_t)lround(clamp(m->gyro_radps, -30000.0, 30000.0) * 65536.0);
            iq.gyro_valid = in.gyro_valid;
            iq.setpoint_valid = in.setpoint_valid;
            iq.motor_cmd_valid = in.motor_cmd_valid;
            updated = mn_odomq_update(&m->odomq, &iq, &m->reportq) == MN_OK &&
                      mn_odomq_report_to_float(&m->odomq, &m->reportq, &m->report) == MN_OK;
        } else {
            updated = mn_odom_update(&m->odom, &in, (mn_real_t)m->odom_dt_s, &m->report) == MN_OK;
        }
        if (m->fused_ok && m->acc_s > 0) {
            mn_fused_input_t fi;
            memset(&fi, 0, sizeof fi);
            fi.odom = in;
            fi.gyro_dtheta_rad = (mn_real_t)m->gyro_acc_rad;
            fi.gyro_dtheta_valid = true;
            fi.accel_valid = c->plant.accel_enabled != 0;
            fi.accel_mps2[0] = (mn_real_t)(m->accel_acc[0] / m->acc_s);
            fi.accel_mps2[1] = (mn_real_t)(m->accel_acc[1] / m->acc_s);
            m->last_dtheta_rad = m->gyro_acc_rad;
            m->last_accel[0] = fi.accel_mps2[0];
            m->last_accel[1] = fi.accel_mps2[1];
            m->last_accel_valid = fi.accel_valid;
            (void)mn_fused_update(&m->fused, &fi, (mn_real_t)m->acc_s, &m->freport);
            m->gyro_acc_rad = m->accel_acc[0] = m->accel_acc[1] = m->acc_s = 0;
        }
        m->odom_dt_s = 0;
        m->fresh_mask = 0;
    }
    mn_pose2d_t pose;
    (void)(c->fixed_point ? mn_odomq_get_pose(&m->odomq, &pose) : mn_odom_get_pose(&m->odom, &pose));
    if (c->mode == MNS_MODE_NESTED_FUSED && !c->fixed_point) {
        (void)mn_fused_get_pose(&m->fused, &pose, NULL);
    }

    if (c->mode == MNS_MODE_OPEN) {
        double t = sim->t_s;
        double duty[MN_WHEEL_COUNT] = {0, 0, 0, 0};
        while (m->open_segment < c->n_waypoints && t >= m->open_segment_end_s[m->open_segment]) {
            m->open_segment++;
        }
        if (m->open_segment < c->n_waypoints) {
            uint32_t k = m->open_segment;
            double t0 = k == 0 ? 0.0 : m->open_segment_end_s[k - 1];
            double frac = (t - t0) / (m->open_segment_end_s[k] - t0);
            const double *b = c->waypoints[k];
            const double *a = k == 0 ? c->start_pose : c->waypoints[k - 1];
            m->ref[0] = a[0] + frac * (b[0] - a[0]);
            m->ref[1] = a[1] + frac * (b[1] - a[1]);
            m->ref[2] = a[2] + frac * wrap(b[2] - a[2]);
            for (int w = 0; w < MN_WHEEL_COUNT; w++) {
                duty[w] = m->open_duty[k][w];
                m->duty_cmd[w] = duty[w];
            }
            master_send(sim, MNS_CMD_DUTY, duty);
        } else {
            const double *b = c->waypoints[c->n_waypoints - 1];
            m->ref[0] = b[0];
            m->ref[1] = b[1];
            m->ref[2] = b[2];
            for (int w = 0; w < MN_WHEEL_COUNT; w++) {
                m->duty_cmd[w] = 0;
            }
            master_send(sim, MNS_CMD_BRAKE, duty);
        }
        /* the nominal wheel speeds of the drive, for the log */
        for (int w = 0; w < MN_WHEEL_COUNT; w++) {
            m->setpoint_radps[w] = 0;
        }
        if (m->open_segment < c->n_waypoints) {
            for (int w = 0; w < MN_WHEEL_COUNT; w++) {
                m->setpoint_radps[w] = duty[w] * wheel_free_speed(&c->plant);
            }
        }
        return;
    }

    mn_wheel_speeds_t wheels;
    if (m->external) {
        if (mn_kin_inverse(&m->kin, &m->external_cmd, &wheels) != MN_OK ||
            mn_kin_desaturate(&wheels, m->posctl.cfg.wheel_max_radps, &wheels) != MN_OK) {
            memset(&wheels, 0, sizeof wheels);
        }
        m->out.arrived = false;
    } else {
        if (c->fixed_point) {
            if (mn_posctlq_step(&m->posctlq, &m->odomq.pose, &m->outq) == MN_OK &&
                mn_posctlq_output_to_float(&m->posctlq, &m->outq, &m->out) == MN_OK) {
                wheels = m->out.wheels;
            } else {
                memset(&wheels, 0, sizeof wheels);
            }
        } else if ((!c->traction.enabled || grip_tick(m, &pose, c->traction.backoff, dt_s) == MN_OK) &&
                   mn_posctl_step(&m->posctl, &pose, (mn_real_t)dt_s, &m->out) == MN_OK) {
            wheels = m->out.wheels;
        } else {
            memset(&wheels, 0, sizeof wheels);
        }
        master_reference(sim);
    }
    double sp[MN_WHEEL_COUNT];
    for (int w = 0; w < MN_WHEEL_COUNT; w++) {
        sp[w] = wheels.w_radps[w];
    }
    if (c->mode == MNS_MODE_SINGLE) {
        /* one loop: the master's PID on the speeds its own odometry measured from the counts */
        double duty[MN_WHEEL_COUNT];
        for (int w = 0; w < MN_WHEEL_COUNT; w++) {
            mn_real_t out = (mn_real_t)m->duty_cmd[w];
            if (updated) {
                if (mn_pid_step(&m->pid[w], (mn_real_t)sp[w], m->report.wheel_radps[w], (mn_real_t)dt_s, &out) != MN_OK) {
                    out = (mn_real_t)m->duty_cmd[w];
                }
            }
            duty[w] = out;
            m->duty_cmd[w] = out;
            m->setpoint_radps[w] = sp[w];
        }
        master_send(sim, MNS_CMD_DUTY, duty);
    } else {
        for (int w = 0; w < MN_WHEEL_COUNT; w++) {
            m->setpoint_radps[w] = sp[w];
        }
        master_send(sim, MNS_CMD_SPEED, sp);
    }
}

/* ---- run ---------------------------------------------------------------------------------- */

static void write_record(const mns_sim_t *sim, mns_log_record_t *r)
{
    const mnp_plant_t *p = &sim->plant;
    const mns_master_t *m = &sim->master;
    const mns_config_t *c = &sim->cfg;
    mn_pose2d_t est;
    (void)(c->fixed_point ? mn_odomq_get_pose(&m->odomq, &est) : mn_odom_get_pose(&m->odom, &est));
    if (c->mode == MNS_MODE_NESTED_FUSED && !c->fixed_point && m->fused_ok) {
        (void)mn_fused_get_pose(&m->fused, &est, NULL); /* the estimate the controller used */
    }
    memset(r, 0, sizeof *r);
    r->t_s = sim->t_s;
    r->x_m = p->pose.x_m;
    r->y_m = p->pose.y_m;
    r->theta_rad = p->pose.theta_rad;
    r->x_est_m = est.x_m;
    r->y_est_m = est.y_m;
    r->theta_est_rad = est.theta_rad;
    r->x_ref_m = m->ref[0];
    r->y_ref_m = m->ref[1];
    r->theta_ref_rad = m->ref[2];
    r->gyro_rate_radps = m->gyro_radps;
    r->gyro_raw_radps = m->gyro_radps + m->gyro_bias_radps;
    for (int s = 0; s < MNS_SLAVE_COUNT; s++) {
        for (int k = 0; k < 2; k++) {
            int w = sim->slave[s].wheel[k];
            double set = c->mode == MNS_MODE_NESTED || c->mode == MNS_MODE_NESTED_SLIP ||
                                 c->mode == MNS_MODE_NESTED_SLIP_PAPER || c->mode == MNS_MODE_NESTED_FUSED
                             ? sim->slave[s].setpoint_radps[k]
                             : m->setpoint_radps[w];
            double meas = c->mode == MNS_MODE_SINGLE ? (double)m->report.wheel_radps[w] : sim->slave[s].meas_radps[k];
            r->rpm_set[w] = set * RADPS_TO_RPM;
            r->rpm_meas[w] = meas * RADPS_TO_RPM;
            r->duty[w] = sim->slave[s].duty[k];
        }
    }
    for (int w = 0; w < MN_WHEEL_COUNT; w++) {
        r->enc_counts[w] = m->counts[w];
        r->slip_true_mps[w] = p->slip_mps[w];
        r->slip_flag[w] = (uint8_t)((m->report.slip_mask >> w) & 1u);
        r->current_a[w] = p->motor_current_a[w];
    }
    r->vx_mps = p->vx_mps;
    r->vy_mps = p->vy_mps;
    r->omega_radps = p->omega_radps;
    for (int s = 0; s < MNS_SLAVE_COUNT; s++) {
        for (int k = 0; k < 2; k++) {
            r->trc_slip[sim->slave[s].wheel[k]] = c->traction.enabled ? sim->slave[s].trc[k].slip : 0;
        }
    }
    r->a_grip_mps2 = c->traction.enabled ? m->grip.a_grip_mps2 : 0.0;
    r->mu_est = c->traction.enabled ? m->grip.mu_est : 0.0;
    r->arrived = (uint8_t)(c->mode == MNS_MODE_OPEN ? sim->t_s >= sim->open_end_s : m->out.arrived);
    r->gyro_dtheta_rad = m->last_dtheta_rad;
    r->accel_mps2[0] = m->last_accel[0];
    r->accel_mps2[1] = m->last_accel[1];
    r->accel_valid = (uint8_t)m->last_accel_valid;
    mn_pose2d_t fp = {0, 0, 0};
    mn_real_t fcov[6] = {0, 0, 0, 0, 0, 0};
    if (m->fused_ok) {
        (void)mn_fused_get_pose(&m->fused, &fp, fcov);
    }
    r->fused_pose[0] = fp.x_m;
    r->fused_pose[1] = fp.y_m;
    r->fused_pose[2] = fp.theta_rad;
    for (int k = 0; k < 6; k++) {
        r->fused_pose_cov[k] = fcov[k];
        r->fused_twist_cov[k] = m->freport.twist_cov[k];
    }
    r->fused_twist[0] = m->freport.twist.vx_mps;
    r->fused_twist[1] = m->freport.twist.vy_mps;
    r->fused_twist[2] = m->freport.twist.omega_radps;
    r->fused_accel_status = m->freport.accel_status;
    r->fused_deweight_mask = m->freport.deweight_mask;
}

mn_status_t mns_step(mns_sim_t *sim, mns_log_record_t *rec)
{
    if (sim == NULL) {
        return MN_ERR_NULL;
    }
    if (sim->finished) {
        return MN_ERR_STATE;
    }
    const mns_config_t *c = &sim->cfg;
    const double dt_rpm = 1.0 / (double)c->rpm_hz;
    const double dt_pos = 1.0 / (double)c->position_hz;
    for (uint32_t k = 0; k < sim->rpm_per_pos; k++) {
        for (int s = 0; s < MNS_SLAVE_COUNT; s++) {
            slave_tick(sim, s, dt_rpm);
        }
        if (k == 0) {
            master_tick(sim, dt_pos);
            if (rec != NULL) {
                write_record(sim, rec);
            }
        }
        /* the master samples the gyro and the accelerometer at rpm_hz (SPI, between its loops) */
        {
            mns_master_t *m = &sim->master;
            m->gyro_acc_rad += (sim->plant.gyro_rate_radps - m->gyro_bias_radps) * dt_rpm;
            if (c->plant.accel_enabled) {
                m->accel_acc[0] += (sim->plant.accel_mps2[0] - m->accel_bias_mps2[0]) * dt_rpm;
                m->accel_acc[1] += (sim->plant.accel_mps2[1] - m->accel_bias_mps2[1]) * dt_rpm;
            }
            m->acc_s += dt_rpm;
        }
        mn_status_t st = mnp_step(&sim->plant, &sim->inputs, dt_rpm);
        if (st != MN_OK) {
            sim->finished = true;
            return st;
        }
        sim->tick += sim->ticks_per_rpm;
    }
    sim->records++;
    sim->pos_ticks++;
    bool arrived = c->mode == MNS_MODE_OPEN ? sim->t_s >= sim->open_end_s
                                            : (!sim->master.external && sim->master.out.arrived);
    if (arrived) {
        if (sim->arrived_since_s < 0) {
            sim->arrived_since_s = sim->t_s;
        }
    } else {
        sim->arrived_since_s = -1.0;
    }
    bool settled = c->settle_s > 0 && sim->arrived_since_s >= 0 && sim->t_s - sim->arrived_since_s >= c->settle_s - 1e-9;
    sim->t_s = (double)sim->pos_ticks * dt_pos;
    if (settled || sim->records >= mns_max_records(c)) {
        sim->finished = true;
    }
    return MN_OK;
}

mn_status_t mns_run(mns_sim_t *sim, mns_log_record_t *buf, uint32_t capacity, uint32_t *n_written)
{
    if (sim == NULL || n_written == NULL || (buf == NULL && capacity > 0)) {
        return MN_ERR_NULL;
    }
    uint32_t n = 0;
    while (n < capacity && !sim->finished) {
        mn_status_t st = mns_step(sim, &buf[n]);
        if (st != MN_OK) {
            *n_written = n;
            return st;
        }
        n++;
    }
    *n_written = n;
    return MN_OK;
}

bool mns_finished(const mns_sim_t *sim) { return sim == NULL || sim->finished; }

mn_status_t mns_set_chassis_command(mns_sim_t *sim, const mn_chassis_speeds_t *cmd)
{
    if (sim == NULL) {
        return MN_ERR_NULL;
    }
    if (sim->cfg.mode == MNS_MODE_OPEN || sim->finished) {
        return MN_ERR_STATE;
    }
    if (cmd == NULL) {
        sim->master.external = false;
        return MN_OK;
    }
    if (!finite(cmd->vx_mps) || !finite(cmd->vy_mps) || !finite(cmd->omega_radps)) {
        return MN_ERR_NONFINITE;
    }
    sim->master.external = true;
    sim->master.external_cmd = *cmd;
    return MN_OK;
}
