/*
 * Plant validation against independent physics. Every expected value below is derived
 * by hand in the comment above it (or in docs/plant.md) from the parameters, never taken from a
 * run of the model.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <math.h>
#include <string.h>
#include <cmocka.h>

#include "mecanav/plant.h"

#define G 9.80665
#define PI 3.14159265358979323846
#define RPM (2.0 * PI / 60.0)

static mnp_plant_t g_plant; /* large (encoder edge buffers): static, not on the stack */
static mnp_plant_t g_plant2;

static mnp_params_t nominal(void)
{
    mnp_params_t p;
    assert_int_equal(mnp_params_default(&p), MN_OK);
    p.spread_wheel_radius = 0.0;
    p.spread_motor_constants = 0.0;
    p.spread_friction = 0.0;
    return p;
}

static mnp_inputs_t drive(double d_fl, double d_fr, double d_rl, double d_rr, double vbat)
{
    mnp_inputs_t in;
    assert_int_equal(mnp_inputs_idle(&in, vbat), MN_OK);
    double d[4] = {d_fl, d_fr, d_rl, d_rr};
    for (int i = 0; i < 4; ++i) {
        in.motor[i].pwm_duty = fabs(d[i]);
        in.motor[i].dir = d[i] >= 0.0;
    }
    return in;
}

static void run(mnp_plant_t *p, const mnp_inputs_t *in, double t_s, double dt_s)
{
    long n = lround(t_s / dt_s);
    for (long k = 0; k < n; ++k) {
        assert_int_equal(mnp_step(p, in, dt_s), MN_OK);
    }
}

/* ---- API contract ------------------------------------------------------------------------- */

static void test_param_table(void **state)
{
    (void)state;
    mnp_params_t p;
    assert_int_equal(mnp_params_default(&p), MN_OK);
    uint32_t bad = 999;
    assert_int_equal(mnp_params_check(&p, &bad), MN_OK);
    assert_true(mnp_param_count() > 40);
    for (uint32_t i = 0; i < mnp_param_count(); ++i) {
        const mnp_param_desc_t *d = mnp_param_desc(i);
        assert_non_null(d);
        uint32_t j;
        assert_int_equal(mnp_param_find(d->key, &j), MN_OK);
        assert_int_equal(j, i); /* keys are unique */
        assert_true(d->min <= d->max);
    }
    assert_null(mnp_param_desc(mnp_param_count()));
    uint32_t idx;
    assert_int_equal(mnp_param_find("motor.no_such_key", &idx), MN_ERR_RANGE);
    assert_int_equal(mnp_param_find("motor.resistance_ohm", &idx), MN_OK);
    mnp_params_t before = p;
    assert_int_equal(mnp_param_set(&p, idx, -1.0), MN_ERR_RANGE);
    assert_int_equal(mnp_param_set(&p, idx, NAN), MN_ERR_NONFINITE);
    assert_memory_equal(&before, &p, sizeof p);
    assert_int_equal(mnp_param_set(&p, idx, 0.5), MN_OK);
    assert_true(p.motor_resistance_ohm == 0.5);
    assert_int_equal(mnp_param_find("encoder.cpr", &idx), MN_OK);
    assert_int_equal(mnp_param_set(&p, idx, 100.5), MN_ERR_RANGE);
    assert_int_equal(mnp_param_set(&p, idx, 1000.0), MN_OK);
    assert_int_equal(p.encoder_cpr, 1000);
    p.gear_efficiency = 1.5;
    assert_int_equal(mnp_params_check(&p, &bad), MN_ERR_RANGE);
    assert_int_equal(mnp_param_find("gear.efficiency", &idx), MN_OK);
    assert_int_equal(bad, idx);
}

static void test_bad_input_leaves_state_unchanged(void **state)
{
    (void)state;
    mnp_params_t p = nominal();
    mnp_plant_t *pl = &g_plant;
    memset(pl, 0, sizeof *pl);
    mnp_inputs_t in = drive(0.5, 0.5, 0.5, 0.5, 24.0);
    assert_int_equal(mnp_step(pl, &in, 1e-3), MN_ERR_STATE);
    p.mass_kg = -1.0;
    assert_int_equal(mnp_init(pl, &p, NULL, 1, NULL), MN_ERR_RANGE);
    p = nominal();
    assert_int_equal(mnp_init(pl, &p, NULL, 1, NULL), MN_OK);
    run(pl, &in, 0.05, 1e-3);
    g_plant2 = *pl;
    mnp_inputs_t bad = in;
    bad.motor[2].pwm_duty = NAN;
    assert_int_equal(mnp_step(pl, &bad, 1e-3), MN_ERR_NONFINITE);
    bad = in;
    bad.motor[1].pwm_duty = 1.01;
    assert_int_equal(mnp_step(pl, &bad, 1e-3), MN_ERR_RANGE);
    bad = in;
    bad.motor[0].dir = 2;
    assert_int_equal(mnp_step(pl, &bad, 1e-3), MN_ERR_RANGE);
    bad = in;
    bad.battery_v = -1.0;
    assert_int_equal(mnp_step(pl, &bad, 1e-3), MN_ERR_RANGE);
    assert_int_equal(mnp_step(pl, &in, 0.0), MN_ERR_RANGE);
    assert_int_equal(mnp_step(pl, &in, -1e-3), MN_ERR_RANGE);
    assert_int_equal(mnp_step(pl, &in, INFINITY), MN_ERR_NONFINITE);
    assert_int_equal(mnp_step(pl, NULL, 1e-3), MN_ERR_NULL);
    assert_int_equal(mnp_step(NULL, &in, 1e-3), MN_ERR_NULL);
    mnp_floor_t f;
    assert_int_equal(mnp_floor_init(&f, 0.5), MN_OK);
    f.region[0].mu = 1.0;
    f.count = 1;
    f.region[0].x_min_m = 1.0; /* min > max */
    assert_int_equal(mnp_set_floor(pl, &f), MN_ERR_RANGE);
    assert_memory_equal(&g_plant2, pl, sizeof *pl);
}

static void test_floor_map(void **state)
{
    (void)state;
    mnp_floor_t f;
    double mu;
    assert_int_equal(mnp_floor_init(&f, 0.7), MN_OK);
    assert_int_equal(mnp_floor_add_rect(&f, 0.0, 0.0, 1.0, 1.0, 0.3), MN_OK);
    assert_int_equal(mnp_floor_add_rect(&f, 0.5, 0.5, 2.0, 2.0, 0.15), MN_OK);
    assert_int_equal(mnp_floor_mu_at(&f, -0.1, 0.5, &mu), MN_OK);
    assert_true(mu == 0.7);
    assert_int_equal(mnp_floor_mu_at(&f, 0.2, 0.2, &mu), MN_OK);
    assert_true(mu == 0.3);
    assert_int_equal(mnp_floor_mu_at(&f, 0.7, 0.7, &mu), MN_OK);
    assert_true(mu == 0.15); /* the later region wins where they overlap */
    assert_int_equal(mnp_floor_add_rect(&f, 1.0, 0.0, 0.0, 1.0, 0.3), MN_ERR_RANGE);
    assert_int_equal(mnp_floor_add_rect(&f, 0.0, 0.0, 1.0, 1.0, -0.1), MN_ERR_RANGE);
    for (int k = 2; k < MNP_FLOOR_MAX_REGIONS; ++k) {
        assert_int_equal(mnp_floor_add_rect(&f, 0.0, 0.0, 1.0, 1.0, 0.5), MN_OK);
    }
    assert_int_equal(mnp_floor_add_rect(&f, 0.0, 0.0, 1.0, 1.0, 0.5), MN_ERR_OVERFLOW);
}

/* Same seed and inputs: bit-identical; another seed: another unit. */
static void test_deterministic_from_seed(void **state)
{
    (void)state;
    mnp_params_t p;
    assert_int_equal(mnp_params_default(&p), MN_OK);
    mnp_inputs_t in = drive(0.4, 0.6, 0.5, 0.3, 24.0);
    assert_int_equal(mnp_init(&g_plant, &p, NULL, 42, NULL), MN_OK);
    assert_int_equal(mnp_init(&g_plant2, &p, NULL, 42, NULL), MN_OK);
    run(&g_plant, &in, 0.2, 1e-3);
    run(&g_plant2, &in, 0.2, 1e-3);
    assert_memory_equal(&g_plant, &g_plant2, sizeof g_plant);
    /* without edge recording: the same physics and counts, no edge list */
    p.record_edges = 0;
    assert_int_equal(mnp_init(&g_plant2, &p, NULL, 42, NULL), MN_OK);
    run(&g_plant2, &in, 0.2, 1e-3);
    assert_memory_equal(&g_plant.pose, &g_plant2.pose, sizeof g_plant.pose);
    for (int i = 0; i < 4; ++i) {
        assert_int_equal(g_plant.enc[i].count, g_plant2.enc[i].count);
        assert_int_equal(g_plant.enc[i].a, g_plant2.enc[i].a);
        assert_int_equal(g_plant.enc[i].b, g_plant2.enc[i].b);
        assert_true(g_plant.enc[i].edge_count > 0);
        assert_int_equal(g_plant2.enc[i].edge_count, 0);
    }
    p.record_edges = 1;
    assert_int_equal(mnp_init(&g_plant2, &p, NULL, 43, NULL), MN_OK);
    assert_true(g_plant.unit.wheel_radius_m[0] != g_plant2.unit.wheel_radius_m[0]);
    /* spread within its bounds */
    for (int i = 0; i < 4; ++i) {
        assert_true(fabs(g_plant.unit.wheel_radius_m[i] / p.wheel_radius_m - 1.0) <= p.spread_wheel_radius);
        assert_true(fabs(g_plant.unit.motor_kt_nm_per_a[i] / p.motor_kt_nm_per_a - 1.0) <= p.spread_motor_constants);
    }
}

/* ---- physics ------------------------------------------------------------------------------ */

/*
 * No slip: the wheel speeds follow the X layout's inverse kinematics of the chassis twist
 * (written out here, independent of core/kinematics.c):
 *   w_fl = (vx - vy - (lx+ly) w)/r, w_fr = (vx + vy + (lx+ly) w)/r,
 *   w_rl = (vx + vy - (lx+ly) w)/r, w_rr = (vx - vy + (lx+ly) w)/r.
 * Tolerance: the regularised friction creeps s = eps F / sqrt((mu N)^2 - F^2). At cruise a
 * contact carries the rolling resistance share, and with open-loop duties the wheels also push
 * against each other a little; the test requires F < 0.25 mu N (checked), so |s| < 0.26 eps =
 * 2.6e-3 m/s, i.e. s / (r cos 45) < 0.048 rad/s of wheel speed (0.4 % of the ~13 rad/s).
 */
static void test_no_slip_inverse_kinematics(void **state)
{
    (void)state;
    const double twists[4][3] = {{1.0, 0.0, 0.0}, {0.0, 0.8, 0.0}, {0.0, 0.0, 1.5}, {0.6, -0.4, 0.7}};
    mnp_params_t p = nominal();
    double L = p.lx_m + p.ly_m, r = p.wheel_radius_m;
    double ke = 1.0 / (p.motor_kv_rpm_per_v * RPM);
    for (int k = 0; k < 4; ++k) {
        double vx = twists[k][0], vy = twists[k][1], w = twists[k][2];
        double ws[4] = {(vx - vy - L * w) / r, (vx + vy + L * w) / r, (vx + vy - L * w) / r, (vx - vy + L * w) / r};
        /* open-loop duty: back-EMF of the wanted speed (the robot settles near it) */
        double d[4];
        for (int i = 0; i < 4; ++i) {
            d[i] = ws[i] * p.gear_ratio * ke / 24.0;
        }
        mnp_inputs_t in = drive(d[0], d[1], d[2], d[3], 24.0);
        assert_int_equal(mnp_init(&g_plant, &p, NULL, 7, NULL), MN_OK);
        run(&g_plant, &in, 1.5, 1e-3);
        double bvx = g_plant.body_vx_mps, bvy = g_plant.body_vy_mps, bw = g_plant.omega_radps;
        double exp_w[4] = {(bvx - bvy - L * bw) / r, (bvx + bvy + L * bw) / r, (bvx + bvy - L * bw) / r,
                           (bvx - bvy + L * bw) / r};
        for (int i = 0; i < 4; ++i) {
            assert_true(fabs(g_plant.friction_force_n[i]) < 0.25 * p.floor_mu * g_plant.normal_load_n[i]);
            assert_true(fabs(g_plant.wheel_speed_radps[i] - exp_w[i]) < 0.05);
            assert_true(fabs(g_plant.slip_mps[i]) < 2.6e-3);
        }
        /* and the robot moves roughly as commanded (open loop, within the loss of speed) */
        assert_true(fabs(bvx - vx) < 0.1 && fabs(bvy - vy) < 0.1 && fabs(bw - w) < 0.2);
    }
}

/*
 * Largest acceleration. Each contact pushes only along its roller axis a_i, at most mu N_i, and
 * rolling resistance c_rr N_i acts along the free direction b_i. For straight x travel with all
 * four wheels slipping: a_x = sum(mu N_i cos g - c_rr N_i |sin g|) / m = g (mu cos g - c_rr sin g)
 * with g = 45 deg: 9.80665 * 0.70711 * (0.7 - 0.02) = 4.7154 m/s^2 (mu*g times cos 45: the bound of
 * a 45-degree mecanum wheel; load transfer moves N between wheels but not their sum). Tolerance 1 %:
 * the regularisation s / sqrt(s^2 + eps^2) is > 0.995 once |s| > 10 eps = 0.1 m/s.
 * Beyond it the wheels slip: the driver limit is raised so the motors can exceed the grip.
 */
static void check_max_accel(int lateral)
{
    mnp_params_t p = nominal();
    p.driver_current_limit_a = 40.0;
    double d = 1.0;
    mnp_inputs_t in = lateral ? drive(-d, d, d, -d, 24.0) : drive(d, d, d, d, 24.0);
    assert_int_equal(mnp_init(&g_plant, &p, NULL, 3, NULL), MN_OK);
    run(&g_plant, &in, 0.1, 1e-3);
    double v0 = lateral ? g_plant.vy_mps : g_plant.vx_mps;
    run(&g_plant, &in, 0.2, 1e-3);
    double v1 = lateral ? g_plant.vy_mps : g_plant.vx_mps;
    double a = (v1 - v0) / 0.2;
    double expect = G * cos(PI / 4) * (p.floor_mu - p.rolling_resistance);
    assert_true(fabs(a / expect - 1.0) < 0.01);
    for (int i = 0; i < 4; ++i) {
        assert_true(fabs(g_plant.slip_mps[i]) > 0.1);
    }
    assert_true(fabs(g_plant.omega_radps) < 1e-6);
}

static void test_max_acceleration_x(void **state)
{
    (void)state;
    check_max_accel(0);
}

static void test_max_acceleration_y(void **state)
{
    (void)state;
    check_max_accel(1);
}

/*
 * Load transfer at the default driver limit: accelerating forward unloads the front wheels by
 * m a h / (4 lx) each and loads the rear ones by as much (pitch moment balance about the CG); the
 * front wheels (less load) slip and the rear ones grip.
 */
static void test_load_transfer(void **state)
{
    (void)state;
    mnp_params_t p = nominal();
    mnp_inputs_t in = drive(1, 1, 1, 1, 24.0);
    assert_int_equal(mnp_init(&g_plant, &p, NULL, 3, NULL), MN_OK);
    run(&g_plant, &in, 0.15, 1e-3);
    double a = g_plant.body_ax_mps2;
    assert_true(a > 1.0);
    double dn = p.mass_kg * a * p.cg_height_m / (4.0 * p.lx_m);
    double n0 = p.mass_kg * G / 4.0;
    assert_true(fabs(g_plant.normal_load_n[MN_WHEEL_FL] - (n0 - dn)) < 0.01 * n0);
    assert_true(fabs(g_plant.normal_load_n[MN_WHEEL_RR] - (n0 + dn)) < 0.01 * n0);
    assert_true(fabs(g_plant.slip_mps[MN_WHEEL_FL]) > 0.05 && fabs(g_plant.slip_mps[MN_WHEEL_FR]) > 0.05);
    assert_true(fabs(g_plant.slip_mps[MN_WHEEL_RL]) < 0.03 && fabs(g_plant.slip_mps[MN_WHEEL_RR]) < 0.03);
    /* the driver holds the current at its limit while the motors are loaded */
    for (int i = 0; i < 4; ++i) {
        assert_true(fabs(g_plant.motor_current_a[i] - p.driver_current_limit_a) < 1e-9);
    }
}

/*
 * Free motor (wheel on a frictionless floor, no wheel/gear inertia, gear efficiency 1):
 *  - final speed: V = (R + 2 R_sw) I0 + w / kv  =>  w = kv (V - (R + 2 R_sw) I0), I0 = no-load
 *    current: 317 rpm/V * (24 - 0.899 * 0.137) = 7569.0 rpm. Tolerance 0.3 %: the model's friction
 *    is Coulomb + viscous fitted at 7580 rpm, 0.15 % less at 7569 rpm; kt*kv = 1.0025 in the
 *    catalogue (0.25 % of I0 R_tot kv: < 0.01 %).
 *  - mechanical time constant of the RE 40: J R / (kt ke) = 4.66 ms from the catalogue values;
 *    the driver adds 2 R_sw in series: tau = J (R + 2 R_sw) / (kt ke) = 14.0 ms. Measured as the
 *    63.2 % rise time of a 4.8 V step (stall current 5.3 A, below the 6 A limit); tolerance 3 %
 *    (electrical time constant L / R_tot = 0.09 ms adds ~0.7 %, viscous friction 0.3 %).
 */
static mnp_params_t free_motor_params(void)
{
    mnp_params_t p = nominal();
    p.floor_mu = 0.0;
    p.wheel_inertia_kgm2 = 0.0;
    p.gear_inertia_kgm2 = 0.0;
    p.gear_efficiency = 1.0;
    return p;
}

static void test_free_motor_speed(void **state)
{
    (void)state;
    mnp_params_t p = free_motor_params();
    mnp_inputs_t in = drive(1, 1, 1, 1, 24.0);
    assert_int_equal(mnp_init(&g_plant, &p, NULL, 5, NULL), MN_OK);
    run(&g_plant, &in, 0.5, 1e-3);
    double rtot = p.motor_resistance_ohm + 2.0 * p.driver_switch_resistance_ohm;
    double expect_rpm = p.motor_kv_rpm_per_v * (24.0 - rtot * p.motor_no_load_current_a);
    for (int i = 0; i < 4; ++i) {
        double rpm = g_plant.motor_speed_radps[i] / RPM;
        assert_true(fabs(rpm / expect_rpm - 1.0) < 0.003);
        assert_true(fabs(g_plant.motor_current_a[i] / p.motor_no_load_current_a - 1.0) < 0.01);
    }
}

static void test_free_motor_time_constant(void **state)
{
    (void)state;
    mnp_params_t p = free_motor_params();
    mnp_inputs_t in = drive(0.2, 0.2, 0.2, 0.2, 24.0);
    const double dt = 50e-6;
    double speed[2400];
    assert_int_equal(mnp_init(&g_plant, &p, NULL, 5, NULL), MN_OK);
    for (int k = 0; k < 2400; ++k) { /* 120 ms = 8.5 tau */
        assert_int_equal(mnp_step(&g_plant, &in, dt), MN_OK);
        speed[k] = g_plant.motor_speed_radps[0];
        assert_true(fabs(g_plant.motor_current_a[0]) < p.driver_current_limit_a);
    }
    double final = speed[2399];
    double t63 = -1.0;
    for (int k = 1; k < 2400; ++k) {
        if (speed[k] >= 0.63212 * final) {
            double f = (0.63212 * final - speed[k - 1]) / (speed[k] - speed[k - 1]);
            t63 = ((double)k + f) * dt; /* speed[k] is at t = (k + 1) dt */
            break;
        }
    }
    double ke = 1.0 / (p.motor_kv_rpm_per_v * RPM);
    double tau_cat = p.motor_rotor_inertia_kgm2 * p.motor_resistance_ohm / (p.motor_kt_nm_per_a * ke);
    double tau = tau_cat * (p.motor_resistance_ohm + 2.0 * p.driver_switch_resistance_ohm) / p.motor_resistance_ohm;
    assert_true(fabs(tau_cat - 4.66e-3) < 0.02e-3);
    assert_true(fabs(t63 / tau - 1.0) < 0.03);
}

/*
 * Short-circuit brake (BRAKE high, PWM high): the spinning motor sees only its resistance loop:
 * J dw/dt = -kt ke w / R_tot - friction, so w(t) ~ w0 exp(-t / tau) with the same tau = 14.0 ms;
 * coasting (BRAKE high, PWM low: all switches off) decays by friction alone, far slower.
 */
static void test_brake(void **state)
{
    (void)state;
    mnp_params_t p = free_motor_params();
    mnp_inputs_t in = drive(0.2, 0.2, 0.2, 0.2, 24.0); /* short-circuit current 5.3 A < limit */
    assert_int_equal(mnp_init(&g_plant, &p, NULL, 5, NULL), MN_OK);
    run(&g_plant, &in, 0.3, 1e-3);
    g_plant2 = g_plant;
    double w0 = g_plant.motor_speed_radps[0];
    mnp_inputs_t brk = in, coast = in;
    for (int i = 0; i < 4; ++i) {
        brk.motor[i].brake = 1;
        brk.motor[i].pwm_duty = 1.0;
        coast.motor[i].brake = 1;
        coast.motor[i].pwm_duty = 0.0;
    }
    run(&g_plant, &brk, 0.02, 1e-4);
    run(&g_plant2, &coast, 0.02, 1e-4);
    double ke = 1.0 / (p.motor_kv_rpm_per_v * RPM);
    double rtot = p.motor_resistance_ohm + 2.0 * p.driver_switch_resistance_ohm;
    double tau = p.motor_rotor_inertia_kgm2 * rtot / (p.motor_kt_nm_per_a * ke);
    double expect = w0 * exp(-0.02 / tau);
    /* friction torque (<= 4.1 mNm / 14.2e-6 kg m^2 = 290 rad/s^2) takes at most 5.8 rad/s more */
    assert_true(g_plant.motor_speed_radps[0] < expect + 0.5 && g_plant.motor_speed_radps[0] > expect - 6.0);
    assert_true(g_plant2.motor_speed_radps[0] > 0.9 * w0);
    assert_true(g_plant2.motor_current_a[0] == 0.0);
}

/*
 * Energy: supply = copper + driver + friction + gear + slip + rolling losses + change of kinetic
 * and magnetic energy, within 1 %. The test computes the kinetic energy itself from the state and
 * the parameters, and checks the supply ledger against its own integral of the step-averaged
 * terminal voltage times the current (trapezoid at a 50 us step).
 */
static void test_energy_balance(void **state)
{
    (void)state;
    mnp_params_t p;
    assert_int_equal(mnp_params_default(&p), MN_OK); /* with spread */
    mnp_floor_t f;
    assert_int_equal(mnp_floor_init(&f, 0.7), MN_OK);
    assert_int_equal(mnp_floor_add_rect(&f, 0.3, -1.0, 0.6, 0.0, 0.15), MN_OK);
    assert_int_equal(mnp_init(&g_plant, &p, &f, 11, NULL), MN_OK);
    const mnp_inputs_t phases[4] = {drive(0.9, 0.7, 0.8, 1.0, 24.0), drive(-0.3, 0.6, 0.6, -0.3, 24.0),
                                    drive(-0.8, -0.8, -0.8, -0.8, 23.0), drive(0.0, 0.0, 0.0, 0.0, 24.0)};
    const double dt = 50e-6;
    double e_in = 0.0;
    double i_prev[4] = {0, 0, 0, 0};
    for (int ph = 0; ph < 4; ++ph) {
        for (int k = 0; k < 6000; ++k) {
            assert_int_equal(mnp_step(&g_plant, &phases[ph], dt), MN_OK);
            for (int i = 0; i < 4; ++i) {
                e_in += g_plant.motor_voltage_v[i] * 0.5 * (i_prev[i] + g_plant.motor_current_a[i]) * dt;
                i_prev[i] = g_plant.motor_current_a[i];
            }
        }
    }
    const mnp_energy_t *e = &g_plant.energy;
    double jm = p.motor_rotor_inertia_kgm2 + p.gear_inertia_kgm2 + p.wheel_inertia_kgm2 / (p.gear_ratio * p.gear_ratio);
    double ke = 0.5 * p.mass_kg * (g_plant.vx_mps * g_plant.vx_mps + g_plant.vy_mps * g_plant.vy_mps) +
                0.5 * p.yaw_inertia_kgm2 * g_plant.omega_radps * g_plant.omega_radps;
    double mag = 0.0;
    for (int i = 0; i < 4; ++i) {
        ke += 0.5 * jm * g_plant.motor_speed_radps[i] * g_plant.motor_speed_radps[i];
        mag += 0.5 * p.motor_inductance_h * g_plant.motor_current_a[i] * g_plant.motor_current_a[i];
    }
    double losses = e->motor_copper_j + e->driver_j + e->motor_friction_j + e->gear_loss_j + e->slip_j + e->rolling_j;
    assert_true(e->supply_j > 50.0);
    assert_true(e->slip_j > 0.0 && e->rolling_j > 0.0 && e->gear_loss_j > 0.0);
    assert_true(fabs(e->supply_j - (losses + ke + mag)) < 0.01 * e->supply_j);
    assert_true(fabs(e_in - e->supply_j) < 0.01 * e->supply_j);
}

/*
 * A wheel on a mu = 0.15 patch slips while the other three grip. Driver limit 3 A: each wheel
 * then asks its contact for F = eta N kt I / (r cos 45) = 0.81*15*0.0302*3/(0.0762*0.7071) = 20.4 N
 * (less what spins up the wheel); the patch holds 0.15 * 49 = 7.4 N, the floor 0.7 * 49 = 34 N.
 * The patch lies only under the front-left wheel during the run.
 */
static void test_patch_one_wheel_slips(void **state)
{
    (void)state;
    mnp_params_t p = nominal();
    p.driver_current_limit_a = 3.0;
    mnp_floor_t f;
    assert_int_equal(mnp_floor_init(&f, 0.7), MN_OK);
    assert_int_equal(mnp_floor_add_rect(&f, 0.1, 0.15, 0.6, 0.35, 0.15), MN_OK);
    assert_int_equal(mnp_init(&g_plant, &p, &f, 9, NULL), MN_OK);
    mnp_inputs_t in = drive(1, 1, 1, 1, 24.0);
    for (int k = 0; k < 250; ++k) {
        assert_int_equal(mnp_step(&g_plant, &in, 1e-3), MN_OK);
        if (k >= 50) {
            assert_true(g_plant.mu[MN_WHEEL_FL] == 0.15);
            assert_true(fabs(g_plant.slip_mps[MN_WHEEL_FL]) > 0.05);
            for (int i = 1; i < 4; ++i) {
                assert_true(g_plant.mu[i] == 0.7);
                assert_true(fabs(g_plant.slip_mps[i]) < 0.01);
            }
        }
    }
}

/*
 * Encoder: a wheel that does not slip has counts = its motor angle * 4 cpr / (2 pi) to +-1 count
 * (the angle comes from the wheel, the counts from the edge logic); the edges of each step sum to
 * the change of count, each toggles one channel in the quadrature order, their times lie in the
 * step and increase. Cruising straight at ~1 m/s the count also matches the distance driven,
 * dx / r * ratio * 4 cpr / (2 pi), to the creep bound (eps c_rr / mu / v = 0.03 %; allowed 0.1 %).
 */
static void test_encoder(void **state)
{
    (void)state;
    mnp_params_t p = nominal();
    double ke = 1.0 / (p.motor_kv_rpm_per_v * RPM);
    double d = 1.0 / p.wheel_radius_m * p.gear_ratio * ke / 24.0;
    mnp_inputs_t in = drive(d, d, d, d, 24.0);
    assert_int_equal(mnp_init(&g_plant, &p, NULL, 13, NULL), MN_OK);
    const double dt = 1e-3;
    double k4 = 4.0 * p.encoder_cpr / (2.0 * PI);
    int64_t c_cruise[4];
    double x_cruise = 0.0;
    for (int k = 0; k < 1500; ++k) {
        if (k == 1000) { /* start-up (with load-transfer slip) is over */
            for (int i = 0; i < 4; ++i) {
                c_cruise[i] = g_plant.enc[i].count;
            }
            x_cruise = g_plant.pose.x_m;
        }
        int64_t c0 = g_plant.enc[1].count;
        uint8_t a = g_plant.enc[1].a, b = g_plant.enc[1].b;
        assert_int_equal(mnp_step(&g_plant, &in, dt), MN_OK);
        const mnp_encoder_t *en = &g_plant.enc[1];
        assert_int_equal(en->edges_dropped, 0);
        int64_t sum = 0;
        double t_prev = 0.0;
        for (uint32_t e = 0; e < en->edge_count; ++e) {
            const mnp_edge_t *ed = &en->edge[e];
            sum += ed->step;
            assert_true(ed->t_s >= t_prev && ed->t_s <= dt);
            t_prev = ed->t_s;
            assert_int_equal((ed->a != a) + (ed->b != b), 1);
            /* forward: 00 -> 10 -> 11 -> 01: B' = A xor (step < 0) relation of the Gray code */
            int fwd = (a == b) ? (ed->a != a) : (ed->b != b);
            assert_int_equal(fwd, ed->step > 0);
            a = ed->a;
            b = ed->b;
        }
        assert_int_equal(c0 + sum, en->count);
        assert_int_equal(a, en->a);
        assert_int_equal(b, en->b);
        double c_angle = g_plant.wheel_angle_rad[1] * p.gear_ratio * k4;
        assert_true(fabs((double)en->count - c_angle) <= 1.0);
    }
    assert_true(g_plant.enc[1].count > 50000);
    double c_dist = (g_plant.pose.x_m - x_cruise) / p.wheel_radius_m * p.gear_ratio * k4;
    assert_true(c_dist > 20000.0);
    for (int i = 0; i < 4; ++i) {
        assert_true(fabs((double)(g_plant.enc[i].count - c_cruise[i]) / c_dist - 1.0) < 1e-3);
    }
}

/* Edge times at constant speed: spacing 1 / (w k4) between edges, also across step boundaries. */
static void test_encoder_edge_times(void **state)
{
    (void)state;
    mnp_params_t p = free_motor_params();
    mnp_inputs_t in = drive(0.3, 0.3, 0.3, 0.3, 24.0);
    assert_int_equal(mnp_init(&g_plant, &p, NULL, 5, NULL), MN_OK);
    run(&g_plant, &in, 0.3, 1e-3);
    const double dt = 1e-4;
    double k4 = 4.0 * p.encoder_cpr / (2.0 * PI);
    double last = NAN;
    int checked = 0;
    for (int k = 0; k < 200; ++k) {
        double w = g_plant.motor_speed_radps[2];
        assert_int_equal(mnp_step(&g_plant, &in, dt), MN_OK);
        const mnp_encoder_t *en = &g_plant.enc[2];
        for (uint32_t e = 0; e < en->edge_count; ++e) {
            double t = (double)k * dt + en->edge[e].t_s;
            if (!isnan(last)) {
                assert_true(fabs((t - last) * w * k4 - 1.0) < 1e-3);
                ++checked;
            }
            last = t;
        }
    }
    assert_true(checked > 1000);
}

/* Gyro without noise/bias: reading = round(rate * 80 LSB/(deg/s)), clipped at +-300 deg/s. */
static void test_gyro_quantisation_and_range(void **state)
{
    (void)state;
    mnp_params_t p = nominal();
    p.gyro_noise_density_dps_rthz = 0.0;
    p.gyro_bias_sigma_dps = 0.0;
    p.gyro_bias_drift_dps_rts = 0.0;
    double L = p.lx_m + p.ly_m;
    double ke = 1.0 / (p.motor_kv_rpm_per_v * RPM);
    double d = 1.0 * L / p.wheel_radius_m * p.gear_ratio * ke / 24.0; /* ~1 rad/s */
    mnp_inputs_t in = drive(-d, d, -d, d, 24.0);
    assert_int_equal(mnp_init(&g_plant, &p, NULL, 1, NULL), MN_OK);
    run(&g_plant, &in, 1.5, 1e-3);
    double w = g_plant.omega_radps;
    assert_true(w > 0.5);
    double lsb = w * 180.0 / PI * 80.0;
    assert_true(fabs((double)g_plant.gyro_rate_lsb - lsb) <= 0.5 + 1e-3 * fabs(lsb));
    assert_true(fabs(g_plant.gyro_rate_radps - g_plant.gyro_rate_lsb / 80.0 * PI / 180.0) < 1e-12);
    assert_int_equal(g_plant.gyro_saturated, 0);
    /* full rotation: top speed ~ 4 m/s / 0.47 m > 300 deg/s */
    mnp_inputs_t spin = drive(-1, 1, -1, 1, 24.0);
    run(&g_plant, &spin, 2.0, 1e-3);
    assert_true(g_plant.omega_radps * 180.0 / PI > 310.0);
    assert_int_equal(g_plant.gyro_rate_lsb, 24000);
    assert_int_equal(g_plant.gyro_saturated, 1);
}

/*
 * Substep convergence: the slip-limited acceleration run at the default 50 us substep and at
 * 12.5 us agrees to 0.1 % in speed and 1 mm in position after 0.3 s (the scheme is
 * first order; docs/plant.md "Integration").
 */
static void test_substep_convergence(void **state)
{
    (void)state;
    mnp_params_t p = nominal();
    mnp_inputs_t in = drive(1.0, 0.8, 0.9, 1.0, 24.0);
    assert_int_equal(mnp_init(&g_plant, &p, NULL, 3, NULL), MN_OK);
    p.substep_s = 12.5e-6;
    assert_int_equal(mnp_init(&g_plant2, &p, NULL, 3, NULL), MN_OK);
    run(&g_plant, &in, 0.3, 1e-3);
    run(&g_plant2, &in, 0.3, 1e-3);
    double v1 = hypot(g_plant.vx_mps, g_plant.vy_mps), v2 = hypot(g_plant2.vx_mps, g_plant2.vy_mps);
    assert_true(v1 > 0.5);
    assert_true(fabs(v1 / v2 - 1.0) < 0.001);
    assert_true(hypot(g_plant.pose.x_m - g_plant2.pose.x_m, g_plant.pose.y_m - g_plant2.pose.y_m) < 1e-3);
    assert_true(fabs(g_plant.pose.theta_rad - g_plant2.pose.theta_rad) < 1e-3);
}

/*
 * Accelerometer (noise and bias off): in a steady slip-limited run the chassis accelerates at a
 * constant 4.715 m/s^2 (see the max-acceleration test), so after the filter's settling (one pole
 * at 100 Hz: 1.6 ms) the reading equals the test's own finite difference of the true velocity.
 */
static void test_accelerometer(void **state)
{
    (void)state;
    mnp_params_t p = nominal();
    p.accel_enabled = 1;
    p.accel_noise_density_mps2_rthz = 0.0;
    p.accel_bias_sigma_mps2 = 0.0;
    p.driver_current_limit_a = 40.0;
    mnp_inputs_t in = drive(1, 1, 1, 1, 24.0);
    assert_int_equal(mnp_init(&g_plant, &p, NULL, 3, NULL), MN_OK);
    run(&g_plant, &in, 0.1, 1e-3);
    double v0 = g_plant.body_vx_mps;
    assert_int_equal(mnp_step(&g_plant, &in, 1e-3), MN_OK);
    double a_fd = (g_plant.body_vx_mps - v0) / 1e-3;
    assert_true(fabs(g_plant.accel_mps2[0] - a_fd) < 0.01 * a_fd);
    assert_true(fabs(g_plant.accel_mps2[1]) < 1e-6);
    /* disabled: stays zero */
    p.accel_enabled = 0;
    assert_int_equal(mnp_init(&g_plant2, &p, NULL, 3, NULL), MN_OK);
    run(&g_plant2, &in, 0.05, 1e-3);
    assert_true(g_plant2.accel_mps2[0] == 0.0);
}

/*
 * Random draws have the documented distributions (over 400 seeds): wheel radius uniform in
 * r (1 +- f): mean r, variance (f r)^2 / 3 (sample-variance scatter for a uniform: 2.2 % over
 * 1600 wheels; allowed 10 %); initial gyro bias N(0, sigma) (scatter 3.5 %, allowed 15 %); bias
 * random walk: variance of the change over T is q^2 T (q raised to 0.1 deg/s/sqrt(s) and noise
 * off so the run is short; scatter 7 %, allowed 25 %).
 */
static void test_random_draws(void **state)
{
    (void)state;
    mnp_params_t p;
    assert_int_equal(mnp_params_default(&p), MN_OK);
    p.gyro_noise_density_dps_rthz = 0.0;
    p.gyro_bias_drift_dps_rts = 0.1;
    p.substep_s = 2e-4;
    const int n = 400;
    const double T = 1.0;
    double sr = 0.0, sr2 = 0.0, sb2 = 0.0, sd2 = 0.0;
    mnp_inputs_t idle;
    assert_int_equal(mnp_inputs_idle(&idle, 24.0), MN_OK);
    for (int k = 0; k < n; ++k) {
        assert_int_equal(mnp_init(&g_plant, &p, NULL, (uint64_t)k * 7919u + 1u, NULL), MN_OK);
        for (int i = 0; i < 4; ++i) {
            double x = g_plant.unit.wheel_radius_m[i] / p.wheel_radius_m - 1.0;
            sr += x;
            sr2 += x * x;
        }
        double b0 = g_plant.gyro_bias_dps;
        sb2 += b0 * b0;
        for (int j = 0; j < 4; ++j) {
            assert_int_equal(mnp_step(&g_plant, &idle, T / 4), MN_OK);
        }
        double db = g_plant.gyro_bias_dps - b0;
        sd2 += db * db;
    }
    double f = p.spread_wheel_radius;
    assert_true(fabs(sr / (4 * n)) < 0.1 * f);
    assert_true(fabs(sr2 / (4 * n) / (f * f / 3.0) - 1.0) < 0.10);
    assert_true(fabs(sb2 / n / (p.gyro_bias_sigma_dps * p.gyro_bias_sigma_dps) - 1.0) < 0.15);
    assert_true(fabs(sd2 / n / (p.gyro_bias_drift_dps_rts * p.gyro_bias_drift_dps_rts * T) - 1.0) < 0.25);
}

/*
 * LMD18200 thermal model: junction temperature T' = (T_amb + P R_th - T) / tau with the
 * conduction loss P = i^2 * 2 R_sw. A heavy robot (1000 kg) keeps every driver at its 6 A limit
 * for seconds: P = 36 * 0.6 = 21.6 W. With R_th = 51 K/W (no heatsink) and tau = 2 s:
 * T = 25 + 1101.6 (1 - exp(-t / 2)), so the thermal flag (145 C) rises at 2 ln(1101.6/981.6)
 * = 0.2307 s and shutdown (170 C) at 2 ln(1101.6/956.6) = 0.2823 s; the bridge then turns off
 * (current to 0) and cooling from 170 C to 150 C takes 2 ln(145/125) = 0.2968 s before restart.
 * Tolerance: 1 % + the 1 ms step.
 */
static void test_driver_thermal_shutdown(void **state)
{
    (void)state;
    mnp_params_t p = nominal();
    p.mass_kg = 1000.0;
    p.yaw_inertia_kgm2 = 60.0;
    p.driver_thermal_resistance_k_per_w = 51.0;
    p.driver_thermal_time_constant_s = 2.0;
    assert_int_equal(mnp_init(&g_plant, &p, NULL, 3, NULL), MN_OK);
    mnp_inputs_t in = drive(1, 1, 1, 1, 24.0);
    double t_flag = -1.0, t_shut = -1.0, t_restart = -1.0;
    for (int k = 1; k <= 1000 && t_restart < 0.0; ++k) {
        assert_int_equal(mnp_step(&g_plant, &in, 1e-3), MN_OK);
        double t = k * 1e-3;
        if (t_flag < 0.0 && g_plant.driver_thermal_flag[0]) {
            t_flag = t;
        }
        if (t_shut < 0.0 && g_plant.driver_shutdown[0]) {
            t_shut = t;
        }
        if (t_shut < 0.0) {
            assert_true(fabs(g_plant.motor_current_a[0] - 6.0) < 1e-9); /* held at the limit */
        } else if (g_plant.driver_shutdown[0] && t > t_shut + 0.005) {
            assert_true(g_plant.motor_current_a[0] == 0.0);
            assert_int_equal(g_plant.driver_thermal_flag[0], 1);
        }
        if (t_shut > 0.0 && t_restart < 0.0 && !g_plant.driver_shutdown[0]) {
            t_restart = t;
        }
    }
    assert_true(fabs(t_flag - 0.2307) < 0.01 * 0.2307 + 1e-3);
    assert_true(fabs(t_shut - 0.2823) < 0.01 * 0.2823 + 1e-3);
    assert_true(fabs(t_restart - t_shut - 0.2968) < 0.01 * 0.2968 + 2e-3);
    /* thermal levels must be ordered */
    p.driver_shutdown_hysteresis_k = 160.0;
    uint32_t bad, idx;
    assert_int_equal(mnp_params_check(&p, &bad), MN_ERR_RANGE);
    assert_int_equal(mnp_param_find("driver.shutdown_hysteresis_k", &idx), MN_OK);
    assert_int_equal(bad, idx);
}

/* mnp_drive_substep: with the shaft held at 0 and duty 1 the driver holds its current limit and
 * the shaft torque is k_t I_limit (no friction, no gear loss at standstill); with the wheels in
 * the air (mu 0, no rolling resistance: no ground torque) integrating J dw/dt = torque by hand
 * (explicit Euler, the plant's step) gives the plant's own motor speed and current. */
static void test_drive_substep(void **state)
{
    (void)state;
    mnp_params_t p = nominal();
    assert_int_equal(mnp_init(&g_plant, &p, NULL, 1, NULL), MN_OK);
    mnp_motor_input_t in = {1.0, 1, 0};
    double tq = -1.0;
    for (int k = 0; k < 200; ++k) {
        assert_int_equal(mnp_drive_substep(&g_plant, 0, &in, 24.0, 0.0, 5e-5, &tq), MN_OK);
    }
    assert_true(fabs(tq - p.motor_kt_nm_per_a * p.driver_current_limit_a) < 1e-12);
    double i0 = g_plant.motor_current_a[0];
    assert_int_equal(mnp_drive_substep(&g_plant, 4, &in, 24.0, 0.0, 5e-5, &tq), MN_ERR_RANGE);
    assert_int_equal(mnp_drive_substep(&g_plant, 0, &in, 24.0, 0.0, 0.0, &tq), MN_ERR_RANGE);
    assert_int_equal(mnp_drive_substep(&g_plant, 0, &in, 24.0, NAN, 5e-5, &tq), MN_ERR_NONFINITE);
    assert_int_equal(mnp_drive_substep(&g_plant, 0, NULL, 24.0, 0.0, 5e-5, &tq), MN_ERR_NULL);
    assert_true(g_plant.motor_current_a[0] == i0);

    p.floor_mu = 0.0;
    p.rolling_resistance = 0.0;
    assert_int_equal(mnp_init(&g_plant, &p, NULL, 1, NULL), MN_OK);
    assert_int_equal(mnp_init(&g_plant2, &p, NULL, 1, NULL), MN_OK);
    mnp_inputs_t pins = drive(0.3, -0.6, 1.0, 0.05, 24.0);
    double w[4] = {0.0, 0.0, 0.0, 0.0};
    double h = p.substep_s;
    for (int k = 0; k < 400; ++k) {
        assert_int_equal(mnp_step(&g_plant, &pins, h), MN_OK);
        for (uint32_t i = 0; i < 4; ++i) {
            assert_int_equal(mnp_drive_substep(&g_plant2, i, &pins.motor[i], 24.0, w[i], h, &tq), MN_OK);
            w[i] += tq / g_plant.j_motor_kgm2 * h;
        }
    }
    for (int i = 0; i < 4; ++i) {
        assert_true(fabs(w[i] - g_plant.motor_speed_radps[i]) <= 1e-9 * fabs(g_plant.motor_speed_radps[i]));
        assert_true(fabs(g_plant2.motor_current_a[i] - g_plant.motor_current_a[i]) < 1e-12);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_param_table),
        cmocka_unit_test(test_bad_input_leaves_state_unchanged),
        cmocka_unit_test(test_floor_map),
        cmocka_unit_test(test_deterministic_from_seed),
        cmocka_unit_test(test_no_slip_inverse_kinematics),
        cmocka_unit_test(test_max_acceleration_x),
        cmocka_unit_test(test_max_acceleration_y),
        cmocka_unit_test(test_load_transfer),
        cmocka_unit_test(test_free_motor_speed),
        cmocka_unit_test(test_free_motor_time_constant),
        cmocka_unit_test(test_brake),
        cmocka_unit_test(test_energy_balance),
        cmocka_unit_test(test_patch_one_wheel_slips),
        cmocka_unit_test(test_encoder),
        cmocka_unit_test(test_encoder_edge_times),
        cmocka_unit_test(test_gyro_quantisation_and_range),
        cmocka_unit_test(test_substep_convergence),
        cmocka_unit_test(test_accelerometer),
        cmocka_unit_test(test_random_draws),
        cmocka_unit_test(test_driver_thermal_shutdown),
        cmocka_unit_test(test_drive_substep),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
