/* Odometry: counts conversion, wrap, exact arc against the closed form, reset, modes, slip
 * handling and bad input. Expected values come from hand derivations written out here (the
 * mecanum X-layout wheel equations and the closed-form circle arc), not from the code. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <string.h>
#include <math.h>
#include <stdint.h>
#include <cmocka.h>

#include "mecanav/odometry.h"
#include "est_near.h"

#define LX 0.22
#define LY 0.25
#define RAD 0.0762
#define L (LX + LY)
#define RAD_PER_COUNT (2.0 * EST_PI / (512.0 * 4.0 * 15.0))

static void setup_odom(mn_odometry_t *o, mn_kinematics_t *kin, uint8_t mode, const int32_t counts[4])
{
    assert_int_equal(mn_kin_init_mecanum(kin, LX, LY, RAD), MN_OK);
    mn_odom_config_t cfg;
    assert_int_equal(mn_odom_config_default(&cfg), MN_OK);
    cfg.mode = mode;
    mn_pose2d_t p0 = {0, 0, 0};
    assert_int_equal(mn_odom_init(o, kin, &cfg, counts, &p0), MN_OK);
}

/* Hand-derived forward kinematics of the X layout (least squares of its wheel equations). */
static void hand_forward(const double w[4], double *vx, double *vy, double *om)
{
    *vx = RAD * (w[0] + w[1] + w[2] + w[3]) / 4;
    *vy = RAD * (-w[0] + w[1] + w[2] - w[3]) / 4;
    *om = RAD * (-w[0] + w[1] - w[2] + w[3]) / (4 * L);
}

/* Closed-form pose after time t at constant robot-frame twist from the origin. */
static void arc_closed_form(double vx, double vy, double om, double t, double *x, double *y, double *th)
{
    double a = om * t;
    if (fabs(om) < 1e-12) {
        *x = vx * t;
        *y = vy * t;
    } else {
        *x = (vx * sin(a) - vy * (1 - cos(a))) / om;
        *y = (vx * (1 - cos(a)) + vy * sin(a)) / om;
    }
    *th = remainder(a, 2 * EST_PI);
}

static void test_counts_conversion(void **state)
{
    (void)state;
    mn_encoder_config_t enc = {512, 4, 15};
    mn_real_t k = 0;
    assert_int_equal(mn_odom_rad_per_count(&enc, &k), MN_OK);
    assert_near(k, 2 * EST_PI / 30720.0, 1e-15);
    enc.decoding = 1;
    assert_int_equal(mn_odom_rad_per_count(&enc, &k), MN_OK);
    assert_near(k, 2 * EST_PI / 7680.0, 1e-15);
    enc.decoding = 2;
    assert_int_equal(mn_odom_rad_per_count(&enc, &k), MN_OK);
    assert_near(k, 2 * EST_PI / 15360.0, 1e-15);
    mn_real_t before = k;
    enc.decoding = 3;
    assert_int_equal(mn_odom_rad_per_count(&enc, &k), MN_ERR_RANGE);
    enc.decoding = 4;
    enc.counts_per_turn = 0;
    assert_int_equal(mn_odom_rad_per_count(&enc, &k), MN_ERR_RANGE);
    enc.counts_per_turn = 512;
    enc.gear_ratio = 0;
    assert_int_equal(mn_odom_rad_per_count(&enc, &k), MN_ERR_RANGE);
    enc.gear_ratio = NAN;
    assert_int_equal(mn_odom_rad_per_count(&enc, &k), MN_ERR_NONFINITE);
    assert_int_equal(mn_odom_rad_per_count(NULL, &k), MN_ERR_NULL);
    assert_true(k == before);

    /* One wheel turn of counts on every wheel moves the robot by one circumference. */
    mn_kinematics_t kin;
    mn_odometry_t o;
    int32_t c[4] = {0, 0, 0, 0};
    setup_odom(&o, &kin, MN_ODOM_WHEELS, c);
    mn_odom_input_t in = {0};
    for (int i = 0; i < 4; i++) {
        in.counts[i] = 30720;
    }
    assert_int_equal(mn_odom_update(&o, &in, 0.5, NULL), MN_OK);
    mn_pose2d_t p;
    assert_int_equal(mn_odom_get_pose(&o, &p), MN_OK);
    assert_near(p.x_m, 2 * EST_PI * RAD, 1e-12);
    assert_near(p.y_m, 0, 1e-12);
    assert_near(p.theta_rad, 0, 1e-12);
}

static void test_wrap(void **state)
{
    (void)state;
    mn_kinematics_t kin;
    mn_odometry_t a, b;
    int32_t near_max[4] = {INT32_MAX - 5, INT32_MAX - 100, INT32_MAX, INT32_MAX - 1};
    int32_t zero[4] = {0, 0, 0, 0};
    setup_odom(&a, &kin, MN_ODOM_WHEELS, near_max);
    setup_odom(&b, &kin, MN_ODOM_WHEELS, zero);
    const int32_t d[4] = {40, -20, 300, 240}; /* consistent: 40 - 20 = 300 - 280? no matter */
    mn_odom_input_t ia = {0}, ib = {0};
    mn_odom_report_t ra, rb;
    for (int step = 1; step <= 3; step++) {
        for (int i = 0; i < 4; i++) {
            /* wrap-around addition done in unsigned arithmetic, as a 32-bit hardware counter does */
            ia.counts[i] = (int32_t)(uint32_t)((uint32_t)near_max[i] + (uint32_t)(step * d[i]));
            ib.counts[i] = step * d[i];
        }
        assert_int_equal(mn_odom_update(&a, &ia, 0.01, &ra), MN_OK);
        assert_int_equal(mn_odom_update(&b, &ib, 0.01, &rb), MN_OK);
        for (int i = 0; i < 4; i++) {
            assert_near(ra.wheel_radps[i], d[i] * RAD_PER_COUNT / 0.01, 1e-9);
            assert_near(ra.wheel_radps[i], rb.wheel_radps[i], 0);
        }
    }
    assert_true(ia.counts[2] < 0); /* the counter really wrapped */
    assert_memory_equal(&a.pose, &b.pose, sizeof a.pose);
    /* Negative wrap: from INT32_MIN going backwards. */
    int32_t near_min[4] = {INT32_MIN, INT32_MIN + 1, INT32_MIN, INT32_MIN};
    setup_odom(&a, &kin, MN_ODOM_WHEELS, near_min);
    for (int i = 0; i < 4; i++) {
        ia.counts[i] = (int32_t)(uint32_t)((uint32_t)near_min[i] - 7u);
    }
    assert_int_equal(mn_odom_update(&a, &ia, 0.01, &ra), MN_OK);
    for (int i = 0; i < 4; i++) {
        assert_near(ra.wheel_radps[i], -7 * RAD_PER_COUNT / 0.01, 1e-9);
    }
}

/* Exact arc: the integrator alone, against the closed form, independent of the step count. */
static void test_integrate_twist_closed_form(void **state)
{
    (void)state;
    const double twists[][3] = {{1.2, 0.3, 0.8}, {0.0, -0.7, -1.9}, {2.0, 0.0, 0.0}, {0.4, 0.5, 6.0}};
    const int steps[] = {1, 7, 100, 1000};
    for (size_t t = 0; t < sizeof twists / sizeof twists[0]; t++) {
        for (size_t s = 0; s < sizeof steps / sizeof steps[0]; s++) {
            double T = 1.3;
            mn_pose2d_t p = {0, 0, 0};
            mn_chassis_speeds_t tw = {twists[t][0], twists[t][1], twists[t][2]};
            for (int k = 0; k < steps[s]; k++) {
                assert_int_equal(mn_odom_integrate_twist(&p, &tw, T / steps[s]), MN_OK);
            }
            double x, y, th;
            arc_closed_form(tw.vx_mps, tw.vy_mps, tw.omega_radps, T, &x, &y, &th);
            assert_near(p.x_m, x, 1e-9);
            assert_near(p.y_m, y, 1e-9);
            assert_near(remainder(p.theta_rad - th, 2 * EST_PI), 0, 1e-9);
        }
    }
    /* From a non-zero start pose the arc is the same arc rotated and shifted. */
    mn_pose2d_t p = {1.0, -2.0, 2.5};
    mn_chassis_speeds_t tw = {0.9, -0.4, 1.1};
    assert_int_equal(mn_odom_integrate_twist(&p, &tw, 0.9), MN_OK);
    double x, y, th;
    arc_closed_form(0.9, -0.4, 1.1, 0.9, &x, &y, &th);
    assert_near(p.x_m, 1.0 + cos(2.5) * x - sin(2.5) * y, 1e-12);
    assert_near(p.y_m, -2.0 + sin(2.5) * x + cos(2.5) * y, 1e-12);
    assert_near(remainder(p.theta_rad - (2.5 + th), 2 * EST_PI), 0, 1e-12);
    /* Bad input leaves the pose unchanged. */
    mn_pose2d_t keep = p;
    assert_int_equal(mn_odom_integrate_twist(&p, &tw, 0), MN_ERR_RANGE);
    assert_int_equal(mn_odom_integrate_twist(&p, &tw, -1), MN_ERR_RANGE);
    tw.vx_mps = NAN;
    assert_int_equal(mn_odom_integrate_twist(&p, &tw, 0.1), MN_ERR_NONFINITE);
    assert_int_equal(mn_odom_integrate_twist(NULL, &tw, 0.1), MN_ERR_NULL);
    assert_memory_equal(&p, &keep, sizeof p);
}

/* Constant integer count increments that are kinematically consistent: a constant twist; every
 * mode must follow the closed-form arc of the hand-derived twist. */
static void test_constant_twist_all_modes(void **state)
{
    (void)state;
    /* d_fl + d_fr = d_rl + d_rr (consistency of the X layout) */
    const int32_t d[4] = {100, 300, 80, 320};
    const double dt = 0.01;
    const int N = 400;
    double w[4], vx, vy, om;
    for (int i = 0; i < 4; i++) {
        w[i] = d[i] * RAD_PER_COUNT / dt;
    }
    hand_forward(w, &vx, &vy, &om);
    double x, y, th;
    arc_closed_form(vx, vy, om, N * dt, &x, &y, &th);
    assert_true(fabs(om * N * dt) > 1.0); /* a real arc, not a straight line */
    for (uint8_t mode = 0; mode < MN_ODOM_MODE_COUNT; mode++) {
        mn_kinematics_t kin;
        mn_odometry_t o;
        int32_t c[4] = {1000, -5000, 77, 123456};
        setup_odom(&o, &kin, mode, c);
        mn_odom_input_t in = {0};
        in.gyro_valid = true;
        in.gyro_rate_radps = om;
        mn_odom_report_t rep;
        for (int k = 0; k < N; k++) {
            for (int i = 0; i < 4; i++) {
                c[i] += d[i];
                in.counts[i] = c[i];
            }
            assert_int_equal(mn_odom_update(&o, &in, dt, &rep), MN_OK);
            assert_near(rep.residual_radps, 0, 1e-9);
            assert_int_equal(rep.slip_mask, 0);
            assert_int_equal(rep.slip_wheel, -1);
            for (int t = 0; t < 4; t++) {
                assert_near(rep.gyro_mismatch_radps[t], 0, 1e-9);
            }
            assert_int_equal(rep.mode_used, mode);
        }
        mn_pose2d_t p;
        mn_odom_get_pose(&o, &p);
        assert_near(p.x_m, x, 1e-9);
        assert_near(p.y_m, y, 1e-9);
        assert_near(remainder(p.theta_rad - th, 2 * EST_PI), 0, 1e-9);
    }
}

static void test_straight_line(void **state)
{
    (void)state;
    /* Pure sideways motion: w = (-1, 1, 1, -1) vy / r. */
    const int32_t d[4] = {-50, 50, 50, -50};
    for (uint8_t mode = 0; mode < MN_ODOM_MODE_COUNT; mode++) {
        mn_kinematics_t kin;
        mn_odometry_t o;
        int32_t c[4] = {0, 0, 0, 0};
        setup_odom(&o, &kin, mode, c);
        mn_odom_input_t in = {0};
        in.gyro_valid = true;
        for (int k = 0; k < 250; k++) {
            for (int i = 0; i < 4; i++) {
                c[i] += d[i];
                in.counts[i] = c[i];
            }
            assert_int_equal(mn_odom_update(&o, &in, 0.02, NULL), MN_OK);
        }
        mn_pose2d_t p;
        mn_odom_get_pose(&o, &p);
        assert_near(p.x_m, 0, 1e-12);
        assert_near(p.y_m, 250 * 50 * RAD_PER_COUNT * RAD, 1e-12);
        assert_near(p.theta_rad, 0, 1e-12);
    }
}

static void test_reset(void **state)
{
    (void)state;
    mn_kinematics_t kin;
    mn_odometry_t o;
    int32_t c[4] = {0, 0, 0, 0};
    setup_odom(&o, &kin, MN_ODOM_LSQ_GYRO, c);
    mn_odom_input_t in = {0};
    in.gyro_valid = true;
    in.gyro_rate_radps = 0.3;
    for (int i = 0; i < 4; i++) {
        in.counts[i] = 5000 + 100 * i;
    }
    assert_int_equal(mn_odom_update(&o, &in, 0.1, NULL), MN_OK);
    /* Reset from the current (arbitrary) readings: nothing needs zeroing. */
    const int32_t now[4] = {-77, 123456789, 42, -99999};
    mn_pose2d_t p0 = {3.0, -1.0, 4.0}; /* wrapped to 4 - 2 pi */
    assert_int_equal(mn_odom_reset(&o, now, &p0), MN_OK);
    mn_pose2d_t p;
    mn_odom_get_pose(&o, &p);
    assert_near(p.x_m, 3.0, 0);
    assert_near(p.theta_rad, 4.0 - 2 * EST_PI, 1e-12);
    memcpy(in.counts, now, sizeof in.counts);
    in.gyro_rate_radps = 0;
    assert_int_equal(mn_odom_update(&o, &in, 0.1, NULL), MN_OK);
    mn_odom_get_pose(&o, &p);
    assert_near(p.x_m, 3.0, 1e-15);
    assert_near(p.y_m, -1.0, 1e-15);
    /* Bad reset leaves everything unchanged. */
    mn_odometry_t keep = o;
    mn_pose2d_t bad = {NAN, 0, 0};
    assert_int_equal(mn_odom_reset(&o, now, &bad), MN_ERR_NONFINITE);
    assert_int_equal(mn_odom_reset(&o, NULL, &p0), MN_ERR_NULL);
    assert_memory_equal(&o, &keep, sizeof o);
}

/* Wheel k slips by s (rad/s) on top of a consistent motion. Returns the measured counts deltas. */
static void slip_counts(double vx, double vy, double om, int k, double slip, double dt, int32_t d[4],
                        double w_true[4])
{
    w_true[0] = (vx - vy - L * om) / RAD;
    w_true[1] = (vx + vy + L * om) / RAD;
    w_true[2] = (vx + vy - L * om) / RAD;
    w_true[3] = (vx - vy + L * om) / RAD;
    for (int i = 0; i < 4; i++) {
        double w = w_true[i] + (i == k ? slip : 0);
        d[i] = (int32_t)lround(w * dt / RAD_PER_COUNT);
    }
}

/* One slipping wheel: exactly two triplets agree with the gyro (the paper's erratum); the paper's
 * rule picks by its order among them; the identifier names the wheel from the torque direction. */
static void test_single_slip_modes(void **state)
{
    (void)state;
    const double vx = 1.5, vy = 0.2, om = 0.3, dt = 0.01;
    const int partner[4] = {3, 2, 1, 0}; /* diagonal partner: FL-RR, FR-RL */
    for (int k = 0; k < 4; k++) {
        int32_t d[4];
        double wt[4];
        slip_counts(vx, vy, om, k, 8.0, dt, d, wt); /* spinning faster: accelerating */
        for (uint8_t mode = 0; mode < MN_ODOM_MODE_COUNT; mode++) {
            mn_kinematics_t kin;
            mn_odometry_t o;
            int32_t c[4] = {0, 0, 0, 0};
            setup_odom(&o, &kin, mode, c);
            mn_odom_input_t in = {0};
            memcpy(in.counts, d, sizeof d);
            in.gyro_valid = true;
            in.gyro_rate_radps = om;
            in.setpoint_valid = true;
            in.motor_cmd_valid = true;
            for (int i = 0; i < 4; i++) {
                in.setpoint_radps[i] = wt[i];
                /* accelerating: duty above the back-EMF of the measured speed on every wheel */
                in.motor_cmd[i] = wt[i] / 52.9 + (wt[i] >= 0 ? 0.3 : -0.3);
            }
            in.motor_cmd[k] = (wt[k] + 8.0) / 52.9 + 0.1; /* torque still in the slip's sense */
            mn_odom_report_t rep;
            assert_int_equal(mn_odom_update(&o, &in, dt, &rep), MN_OK);
            /* residual = n_k * slip with n = (1, 1, -1, -1)/2 */
            const double n[4] = {0.5, 0.5, -0.5, -0.5};
            assert_near(rep.residual_radps, n[k] * 8.0, 0.05);
            int consistent = 0;
            for (int t = 0; t < 4; t++) {
                if (fabs(rep.gyro_mismatch_radps[t]) < 0.05) {
                    consistent |= 1 << t;
                }
            }
            assert_int_equal(consistent, (1 << k) | (1 << partner[k]));
            if (mode == MN_ODOM_PAPER_TRIPLET) {
                /* paper order: excl V1=FL, V2=RL, V3=RR, V4=FR; first of the pair in that order */
                const int order_pos[4] = {0, 3, 1, 2};
                int expect = order_pos[k] < order_pos[partner[k]] ? k : partner[k];
                assert_int_equal(rep.triplet_used, expect);
                assert_int_equal(rep.slip_wheel, expect);
            }
            if (mode == MN_ODOM_SLIP_ID) {
                assert_int_equal(rep.slip_wheel, k);
                assert_int_equal(rep.slip_mask, 1 << k);
                assert_int_equal(rep.evidence, MN_SLIP_EV_TORQUE);
                /* negated: the chassis speed is the true one up to count quantisation */
                assert_near(rep.chassis.vx_mps, vx, 2e-3);
                assert_near(rep.chassis.vy_mps, vy, 2e-3);
            }
            if (mode == MN_ODOM_LSQ_GYRO) {
                /* least squares spreads the slip: vx error = r * slip / 4 (hand derivation) */
                assert_near(fabs(rep.chassis.vx_mps - vx), RAD * 8.0 / 4, 2e-3);
            }
        }
    }
}

static void test_gyro_invalid_falls_back(void **state)
{
    (void)state;
    mn_kinematics_t kin;
    mn_odometry_t o;
    int32_t c[4] = {0, 0, 0, 0};
    setup_odom(&o, &kin, MN_ODOM_SLIP_ID, c);
    mn_odom_input_t in = {0};
    const int32_t d[4] = {-100, 100, -100, 100}; /* pure rotation */
    memcpy(in.counts, d, sizeof d);
    in.gyro_valid = false;
    in.gyro_rate_radps = NAN; /* ignored when not valid */
    mn_odom_report_t rep;
    assert_int_equal(mn_odom_update(&o, &in, 0.01, &rep), MN_OK);
    assert_int_equal(rep.mode_used, MN_ODOM_WHEELS);
    assert_false(rep.gyro_used);
    double om = RAD * 4 * 100 * RAD_PER_COUNT / 0.01 / (4 * L);
    assert_near(rep.chassis.omega_radps, om, 1e-9);
}

static void test_set_mode(void **state)
{
    (void)state;
    mn_kinematics_t kin;
    mn_odometry_t o;
    int32_t c[4] = {0, 0, 0, 0};
    setup_odom(&o, &kin, MN_ODOM_WHEELS, c);
    assert_int_equal(mn_odom_set_mode(&o, MN_ODOM_PAPER_TRIPLET), MN_OK);
    assert_int_equal(o.cfg.mode, MN_ODOM_PAPER_TRIPLET);
    mn_odometry_t keep = o;
    assert_int_equal(mn_odom_set_mode(&o, (mn_odom_mode_t)7), MN_ERR_RANGE);
    assert_int_equal(mn_odom_set_mode(NULL, MN_ODOM_WHEELS), MN_ERR_NULL);
    assert_memory_equal(&o, &keep, sizeof o);
}

static void test_bad_input_state_unchanged(void **state)
{
    (void)state;
    mn_kinematics_t kin;
    mn_odometry_t o;
    int32_t c[4] = {10, 20, 30, 40};
    setup_odom(&o, &kin, MN_ODOM_SLIP_ID, c);
    mn_odom_input_t in = {0};
    for (int i = 0; i < 4; i++) {
        in.counts[i] = 1000;
    }
    in.gyro_valid = true;
    mn_odom_report_t rep, rep_keep;
    memset(&rep, 0xA5, sizeof rep);
    rep_keep = rep;
    mn_odometry_t keep = o;
    assert_int_equal(mn_odom_update(NULL, &in, 0.01, &rep), MN_ERR_NULL);
    assert_int_equal(mn_odom_update(&o, NULL, 0.01, &rep), MN_ERR_NULL);
    assert_int_equal(mn_odom_update(&o, &in, 0, &rep), MN_ERR_RANGE);
    assert_int_equal(mn_odom_update(&o, &in, -0.01, &rep), MN_ERR_RANGE);
    assert_int_equal(mn_odom_update(&o, &in, NAN, &rep), MN_ERR_NONFINITE);
    assert_int_equal(mn_odom_update(&o, &in, INFINITY, &rep), MN_ERR_NONFINITE);
    in.gyro_rate_radps = INFINITY;
    assert_int_equal(mn_odom_update(&o, &in, 0.01, &rep), MN_ERR_NONFINITE);
    in.gyro_rate_radps = 0;
    in.setpoint_valid = true;
    in.setpoint_radps[2] = NAN;
    assert_int_equal(mn_odom_update(&o, &in, 0.01, &rep), MN_ERR_NONFINITE);
    in.setpoint_radps[2] = 0;
    in.motor_cmd_valid = true;
    in.motor_cmd[1] = 1.5;
    assert_int_equal(mn_odom_update(&o, &in, 0.01, &rep), MN_ERR_RANGE);
    in.motor_cmd[1] = NAN;
    assert_int_equal(mn_odom_update(&o, &in, 0.01, &rep), MN_ERR_NONFINITE);
    assert_memory_equal(&o, &keep, sizeof o);
    assert_memory_equal(&rep, &rep_keep, sizeof rep);

    /* init: bad config or pose -> error, object untouched */
    mn_odometry_t fresh;
    memset(&fresh, 0x5A, sizeof fresh);
    mn_odometry_t fresh_keep = fresh;
    mn_odom_config_t cfg;
    mn_odom_config_default(&cfg);
    mn_pose2d_t p0 = {0, 0, 0};
    cfg.mode = 9;
    assert_int_equal(mn_odom_init(&fresh, &kin, &cfg, c, &p0), MN_ERR_RANGE);
    mn_odom_config_default(&cfg);
    cfg.encoder.gear_ratio = -1;
    assert_int_equal(mn_odom_init(&fresh, &kin, &cfg, c, &p0), MN_ERR_RANGE);
    mn_odom_config_default(&cfg);
    cfg.slip.residual_threshold_radps = 0;
    assert_int_equal(mn_odom_init(&fresh, &kin, &cfg, c, &p0), MN_ERR_RANGE);
    mn_odom_config_default(&cfg);
    p0.theta_rad = NAN;
    assert_int_equal(mn_odom_init(&fresh, &kin, &cfg, c, &p0), MN_ERR_NONFINITE);
    assert_int_equal(mn_odom_init(&fresh, NULL, &cfg, c, &p0), MN_ERR_NULL);
    assert_memory_equal(&fresh, &fresh_keep, sizeof fresh);
}

/* THE paper table reproduces the paper's equations (2)-(5) at theta = 0 from mecanav's wheels. */
static void test_paper_wheel_map(void **state)
{
    (void)state;
    mn_kinematics_t kin;
    assert_int_equal(mn_kin_init_mecanum(&kin, LX, LY, RAD), MN_OK);
    const double R = L / sqrt(2.0), s45 = sqrt(0.5);
    const double cases[][3] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {0.7, -1.3, 0.4}};
    for (size_t c = 0; c < 4; c++) {
        double vx = cases[c][0], vy = cases[c][1], om = cases[c][2];
        const double paper[4] = {-vx * s45 + vy * s45 + R * om, -vx * s45 - vy * s45 + R * om,
                                 vx * s45 - vy * s45 + R * om, vx * s45 + vy * s45 + R * om};
        mn_chassis_speeds_t ch = {vx, vy, om};
        mn_wheel_speeds_t w;
        assert_int_equal(mn_kin_inverse(&kin, &ch, &w), MN_OK);
        for (int n = 0; n < 4; n++) {
            double v = mn_paper_wheel_map[n].sign * RAD * w.w_radps[mn_paper_wheel_map[n].wheel] / sqrt(2.0);
            assert_near(v, paper[n], 1e-12);
        }
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_counts_conversion),
        cmocka_unit_test(test_wrap),
        cmocka_unit_test(test_integrate_twist_closed_form),
        cmocka_unit_test(test_constant_twist_all_modes),
        cmocka_unit_test(test_straight_line),
        cmocka_unit_test(test_reset),
        cmocka_unit_test(test_single_slip_modes),
        cmocka_unit_test(test_gyro_invalid_falls_back),
        cmocka_unit_test(test_set_mode),
        cmocka_unit_test(test_bad_input_state_unchanged),
        cmocka_unit_test(test_paper_wheel_map),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
