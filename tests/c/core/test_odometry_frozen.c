/* Frozen-encoder detection of the odometry (mecanav/odometry.h, mn_frozen_config_t), in the float
 * module and its fixed-point twin (odometry_q.h: the same detection on the same state).
 *
 * The robot is the reference mecanum X (lx 0.22, ly 0.25, r 0.0762 m), 10 ms updates, the
 * default encoder (512 lines x4, 15:1: 30,720 counts per wheel turn). Wheel speeds come from the
 * kinematics' inverse (tested in test_kinematics); counts are their angles floored to whole
 * counts. Expected behaviour, from the stated rule: a wheel whose count stops while the robot
 * drives forward at 0.5 m/s (6.56 rad/s, 320 counts per update at every wheel) is flagged at its
 * 10th still update, not before, and from then on the translation comes from the triplet without
 * it: exact for consistent wheels, so the position error stops growing (count quantisation only:
 * 1 count = 1.6e-5 m of wheel travel). Without the detection the least-squares estimate loses a
 * quarter of the wheel's contribution every update: vx reads 3/4 of 0.5 m/s, an error growing by
 * 1.25 mm per update (0.5 m/s x 10 ms / 4), i.e. > 50 mm after 60 updates.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>
#include <cmocka.h>

#include "mecanav/kinematics.h"
#include "mecanav/odometry.h"
#include "mecanav/odometry_q.h"
#include "est_near.h"

#define DT 0.01
#define RAD_PER_COUNT (2.0 * EST_PI / (512.0 * 4.0 * 15.0))

typedef struct drive {
    mn_kinematics_t kin;
    double angle[MN_WHEEL_COUNT]; /* true wheel angles, rad */
    int32_t counts[MN_WHEEL_COUNT];
    double x, y; /* true position (heading stays 0) */
} drive_t;

static void drive_init(drive_t *dr)
{
    memset(dr, 0, sizeof *dr);
    assert_int_equal(mn_kin_init_mecanum(&dr->kin, 0.22, 0.25, 0.0762), MN_OK);
}

/* One update of pure translation (vx, vy); wheel `frozen` (or -1) keeps its count. */
static void drive_step(drive_t *dr, double vx, double vy, int frozen)
{
    mn_chassis_speeds_t c = {vx, vy, 0};
    mn_wheel_speeds_t w;
    assert_int_equal(mn_kin_inverse(&dr->kin, &c, &w), MN_OK);
    for (int i = 0; i < MN_WHEEL_COUNT; i++) {
        dr->angle[i] += w.w_radps[i] * DT;
        if (i != frozen) {
            dr->counts[i] = (int32_t)floor(dr->angle[i] / RAD_PER_COUNT);
        }
    }
    dr->x += vx * DT;
    dr->y += vy * DT;
}

static void make_cfg(mn_odom_config_t *cfg, uint8_t mode)
{
    assert_int_equal(mn_odom_config_default(cfg), MN_OK);
    cfg->mode = mode;
}

static mn_odom_input_t float_input(const drive_t *dr, double cmd, bool cmd_valid)
{
    mn_odom_input_t in;
    memset(&in, 0, sizeof in);
    memcpy(in.counts, dr->counts, sizeof in.counts);
    in.gyro_rate_radps = 0;
    in.gyro_valid = true;
    for (int i = 0; i < MN_WHEEL_COUNT; i++) {
        in.motor_cmd[i] = (mn_real_t)cmd;
    }
    in.motor_cmd_valid = cmd_valid;
    return in;
}

static double pos_err(const mn_pose2d_t *p, const drive_t *dr)
{
    return hypot(p->x_m - dr->x, p->y_m - dr->y);
}

/* Float module, every mode: flagged at the 10th still update; the error stops growing. */
static void check_float_mode(uint8_t mode, bool gyro)
{
    drive_t dr;
    drive_init(&dr);
    mn_odom_config_t cfg;
    make_cfg(&cfg, mode);
    mn_odometry_t od, off;
    const mn_pose2d_t zero = {0, 0, 0};
    assert_int_equal(mn_odom_init(&od, &dr.kin, &cfg, dr.counts, &zero), MN_OK);
    const int n_upd = cfg.frozen.updates; /* the documented default, 10 */
    assert_int_equal(n_upd, 10);
    cfg.frozen.updates = 0;
    assert_int_equal(mn_odom_init(&off, &dr.kin, &cfg, dr.counts, &zero), MN_OK);
    mn_odom_report_t rep;
    mn_pose2d_t p;
    double err_at_flag = -1, th_at_flag = 0;
    for (int k = 0; k < 100; k++) {
        drive_step(&dr, 0.5, 0.0, k >= 30 ? 2 : -1); /* RL's count stops at update 30 */
        mn_odom_input_t in = float_input(&dr, 0.3, true);
        in.gyro_valid = gyro;
        assert_int_equal(mn_odom_update(&od, &in, DT, &rep), MN_OK);
        assert_int_equal(mn_odom_update(&off, &in, DT, NULL), MN_OK);
        const int still_updates = k - 30 + 1; /* updates with RL's delta 0 so far */
        if (still_updates < n_upd) {
            assert_int_equal(rep.frozen_mask, 0);
        } else {
            assert_int_equal(rep.frozen_mask, 1u << 2);
            assert_true(rep.slip_mask & (1u << 2));
            assert_int_equal(rep.triplet_used, 2);
            if (still_updates == n_upd) {
                assert_int_equal(mn_odom_get_pose(&od, &p), MN_OK);
                err_at_flag = pos_err(&p, &dr);
                th_at_flag = p.theta_rad;
            }
        }
    }
    assert_int_equal(mn_odom_get_pose(&od, &p), MN_OK);
    const double err_end = pos_err(&p, &dr);
    /* 61 more updates on the triplet, exact for these consistent wheels but for the counts'
     * quantisation (1 count = 1.6e-5 m at the wheel): the heading stays where it was when the
     * wheel was flagged (with the gyro: the gyro's 0), and the position error grows only by the
     * 0.305 m driven since times that heading error */
    assert_near(p.theta_rad, th_at_flag, 1e-4);
    assert_true(fabs(err_end - err_at_flag) <= fabs(th_at_flag) * 0.305 + 1e-4);
    if (gyro && mode != MN_ODOM_WHEELS) {
        assert_near(p.theta_rad, 0.0, 1e-9);
    }
    mn_pose2d_t q;
    assert_int_equal(mn_odom_get_pose(&off, &q), MN_OK);
    if (mode == MN_ODOM_WHEELS || mode == MN_ODOM_LSQ_GYRO || !gyro) {
        /* least squares with RL stuck: 1.25 mm per update over 70 updates */
        assert_true(pos_err(&q, &dr) > 0.05);
    }
    assert_true(err_end < 0.05);
}

static void test_float_wheels(void **s) { (void)s; check_float_mode(MN_ODOM_WHEELS, false); }
static void test_float_lsq_gyro(void **s) { (void)s; check_float_mode(MN_ODOM_LSQ_GYRO, true); }
static void test_float_paper(void **s) { (void)s; check_float_mode(MN_ODOM_PAPER_TRIPLET, true); }
static void test_float_slip_id(void **s) { (void)s; check_float_mode(MN_ODOM_SLIP_ID, true); }
static void test_float_slip_id_no_gyro(void **s) { (void)s; check_float_mode(MN_ODOM_SLIP_ID, false); }

/* No flag without the evidence: at rest (every count still, commands high), diagonal motion
 * (vx = vy: two wheels of the X layout truly stand still) with those wheels undriven, or with
 * no valid commands (the other wheels are consistent: residual within quantisation, < 4 counts),
 * a stopped wheel whose command is under min_duty; the flag clears at the first count change. */
static void test_no_false_flag_and_clear(void **state)
{
    (void)state;
    drive_t dr;
    drive_init(&dr);
    mn_odom_config_t cfg;
    make_cfg(&cfg, MN_ODOM_LSQ_GYRO);
    mn_odometry_t od;
    const mn_pose2d_t zero = {0, 0, 0};
    assert_int_equal(mn_odom_init(&od, &dr.kin, &cfg, dr.counts, &zero), MN_OK);
    mn_odom_report_t rep;
    for (int k = 0; k < 50; k++) { /* at rest */
        mn_odom_input_t in = float_input(&dr, 0.5, true);
        assert_int_equal(mn_odom_update(&od, &in, DT, &rep), MN_OK);
        assert_int_equal(rep.frozen_mask, 0);
    }
    /* diagonal: which wheels stand still follows from the kinematics */
    mn_chassis_speeds_t c = {0.3, 0.3, 0};
    mn_wheel_speeds_t w;
    assert_int_equal(mn_kin_inverse(&dr.kin, &c, &w), MN_OK);
    int standing = 0;
    for (int i = 0; i < MN_WHEEL_COUNT; i++) {
        standing += fabs(w.w_radps[i]) < 1e-9;
    }
    assert_int_equal(standing, 2);
    for (int k = 0; k < 50; k++) {
        drive_step(&dr, 0.3, 0.3, -1);
        mn_odom_input_t in = float_input(&dr, 0.4, true);
        for (int i = 0; i < MN_WHEEL_COUNT; i++) {
            if (fabs(w.w_radps[i]) < 1e-9) {
                in.motor_cmd[i] = 0.0; /* not driven */
            }
        }
        assert_int_equal(mn_odom_update(&od, &in, DT, &rep), MN_OK);
        assert_int_equal(rep.frozen_mask, 0);
        in.motor_cmd_valid = false;
        mn_odometry_t copy = od;
        assert_int_equal(mn_odom_update(&copy, &in, DT, &rep), MN_OK);
        assert_int_equal(rep.frozen_mask, 0);
    }
    /* a stopped wheel, others forward, its command 0.05 < min_duty 0.10: not flagged */
    for (int k = 0; k < 30; k++) {
        drive_step(&dr, 0.5, 0.0, 1);
        mn_odom_input_t in = float_input(&dr, 0.3, true);
        in.motor_cmd[1] = 0.05;
        assert_int_equal(mn_odom_update(&od, &in, DT, &rep), MN_OK);
        assert_int_equal(rep.frozen_mask, 0);
    }
    /* the same with -0.3 (driven backwards): flagged at the 10th update */
    for (int k = 0; k < 10; k++) {
        drive_step(&dr, 0.5, 0.0, 1);
        mn_odom_input_t in = float_input(&dr, 0.3, true);
        in.motor_cmd[1] = -0.3;
        assert_int_equal(mn_odom_update(&od, &in, DT, &rep), MN_OK);
        assert_int_equal(rep.frozen_mask, k == 9 ? 1u << 1 : 0u);
    }
    /* it counts again: cleared at once, least squares again */
    drive_step(&dr, 0.5, 0.0, -1);
    mn_odom_input_t in = float_input(&dr, 0.3, true);
    assert_int_equal(mn_odom_update(&od, &in, DT, &rep), MN_OK);
    assert_int_equal(rep.frozen_mask, 0);
    assert_int_equal(rep.triplet_used, -1);
    /* reset forgets the runs */
    for (int k = 0; k < 9; k++) {
        drive_step(&dr, 0.5, 0.0, 0);
        in = float_input(&dr, 0.3, true);
        assert_int_equal(mn_odom_update(&od, &in, DT, &rep), MN_OK);
    }
    assert_int_equal(mn_odom_reset(&od, dr.counts, &zero), MN_OK);
    drive_step(&dr, 0.5, 0.0, 0);
    in = float_input(&dr, 0.3, true);
    assert_int_equal(mn_odom_update(&od, &in, DT, &rep), MN_OK);
    assert_int_equal(rep.frozen_mask, 0); /* 1 still update after the reset, not 10 */
}

/* The twin: the same flag at the same update, the same exclusion, its report converts. */
static void check_twin_mode(uint8_t mode, bool gyro)
{
    drive_t dr;
    drive_init(&dr);
    mn_odom_config_t cfg;
    make_cfg(&cfg, mode);
    mn_odometry_t od;
    mn_odomq_t q;
    const mn_pose2d_t zero = {0, 0, 0};
    assert_int_equal(mn_odom_init(&od, &dr.kin, &cfg, dr.counts, &zero), MN_OK);
    assert_int_equal(mn_odomq_init(&q, &dr.kin, &cfg, dr.counts, &zero, DT), MN_OK);
    mn_odom_report_t rep, rq_f;
    mn_odomq_report_t rq;
    for (int k = 0; k < 100; k++) {
        drive_step(&dr, 0.4, -0.2, k >= 20 ? 1 : -1); /* FR stops at update 20 */
        mn_odom_input_t in = float_input(&dr, 0.3, true);
        in.gyro_valid = gyro;
        mn_odomq_input_t iq;
        memset(&iq, 0, sizeof iq);
        memcpy(iq.counts, dr.counts, sizeof iq.counts);
        iq.gyro_valid = gyro;
        for (int i = 0; i < MN_WHEEL_COUNT; i++) {
            iq.motor_cmd_q15[i] = (int16_t)(0.3 * 32767.0);
        }
        iq.motor_cmd_valid = true;
        assert_int_equal(mn_odom_update(&od, &in, DT, &rep), MN_OK);
        assert_int_equal(mn_odomq_update(&q, &iq, &rq), MN_OK);
        assert_int_equal(rq.frozen_mask, rep.frozen_mask);
        assert_int_equal(rq.frozen_mask, k - 20 + 1 >= cfg.frozen.updates ? 1u << 1 : 0u);
        assert_int_equal(mn_odomq_report_to_float(&q, &rq, &rq_f), MN_OK);
        assert_int_equal(rq_f.frozen_mask, rq.frozen_mask);
        if (rq.frozen_mask) {
            assert_int_equal(rq.triplet_used, 1);
            assert_true(rq.slip_mask & 2u);
        }
    }
    mn_pose2d_t pf, pq;
    assert_int_equal(mn_odom_get_pose(&od, &pf), MN_OK);
    assert_int_equal(mn_odomq_get_pose(&q, &pq), MN_OK);
    /* both on the triplet for the last 71 updates; the twin's quanta (test_odometry_q) are far
     * below this over 0.45 m */
    assert_near(pq.x_m, pf.x_m, 1e-3);
    assert_near(pq.y_m, pf.y_m, 1e-3);
    assert_near(pq.theta_rad, pf.theta_rad, 1e-3);
}

static void test_twin_wheels(void **s) { (void)s; check_twin_mode(MN_ODOM_WHEELS, false); }
static void test_twin_lsq_gyro(void **s) { (void)s; check_twin_mode(MN_ODOM_LSQ_GYRO, true); }
static void test_twin_paper(void **s) { (void)s; check_twin_mode(MN_ODOM_PAPER_TRIPLET, true); }
static void test_twin_slip_id(void **s) { (void)s; check_twin_mode(MN_ODOM_SLIP_ID, true); }

/* Configuration: defaults as documented, bad values refused, updates = 0 never flags. */
static void test_config(void **state)
{
    (void)state;
    drive_t dr;
    drive_init(&dr);
    mn_odom_config_t cfg;
    make_cfg(&cfg, MN_ODOM_LSQ_GYRO);
    assert_int_equal(cfg.frozen.updates, 10);
    assert_int_equal(cfg.frozen.min_counts, 4);
    assert_near(cfg.frozen.min_duty, 0.10, 1e-12);
    mn_odometry_t od;
    const mn_pose2d_t zero = {0, 0, 0};
    mn_odom_config_t bad = cfg;
    bad.frozen.min_duty = NAN;
    assert_int_equal(mn_odom_init(&od, &dr.kin, &bad, dr.counts, &zero), MN_ERR_NONFINITE);
    bad = cfg;
    bad.frozen.min_duty = 1.5;
    assert_int_equal(mn_odom_init(&od, &dr.kin, &bad, dr.counts, &zero), MN_ERR_RANGE);
    bad.frozen.min_duty = -0.1;
    assert_int_equal(mn_odom_init(&od, &dr.kin, &bad, dr.counts, &zero), MN_ERR_RANGE);
    bad = cfg;
    bad.frozen.min_counts = 0;
    assert_int_equal(mn_odom_init(&od, &dr.kin, &bad, dr.counts, &zero), MN_ERR_RANGE);
    mn_odomq_t q;
    assert_int_equal(mn_odomq_init(&q, &dr.kin, &bad, dr.counts, &zero, DT), MN_ERR_RANGE);
    cfg.frozen.updates = 0;
    assert_int_equal(mn_odom_init(&od, &dr.kin, &cfg, dr.counts, &zero), MN_OK);
    mn_odom_report_t rep;
    for (int k = 0; k < 300; k++) {
        drive_step(&dr, 0.5, 0.0, 3);
        mn_odom_input_t in = float_input(&dr, 1.0, true);
        assert_int_equal(mn_odom_update(&od, &in, DT, &rep), MN_OK);
        assert_int_equal(rep.frozen_mask, 0);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_float_wheels),   cmocka_unit_test(test_float_lsq_gyro),
        cmocka_unit_test(test_float_paper),    cmocka_unit_test(test_float_slip_id),
        cmocka_unit_test(test_float_slip_id_no_gyro), cmocka_unit_test(test_no_false_flag_and_clear),
        cmocka_unit_test(test_twin_wheels),    cmocka_unit_test(test_twin_lsq_gyro),
        cmocka_unit_test(test_twin_paper),     cmocka_unit_test(test_twin_slip_id),
        cmocka_unit_test(test_config),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
