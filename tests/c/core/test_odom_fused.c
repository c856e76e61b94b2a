/* Fused estimator (odom_fused.h): bad input leaves the state unchanged, configuration ranges,
 * a straight run at 1 m/s from hand-built counts (the X-layout wheel equations), covariance
 * symmetric with a non-negative diagonal, accelerometer faults flagged without an error. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <string.h>
#include <math.h>
#include <stdint.h>
#include <cmocka.h>

#include "mecanav/odom_fused.h"

#define LX 0.22
#define LY 0.25
#define RAD 0.0762
#define RAD_PER_COUNT (2.0 * 3.14159265358979323846 / (512.0 * 4.0 * 15.0))

static mn_kinematics_t kin;
static mn_fused_t f;

static void setup(void)
{
    assert_int_equal(mn_kin_init_mecanum(&kin, LX, LY, RAD), MN_OK);
    mn_fused_config_t c;
    assert_int_equal(mn_fused_config_default(&c), MN_OK);
    const int32_t z[4] = {0, 0, 0, 0};
    const mn_pose2d_t p0 = {0, 0, 0};
    assert_int_equal(mn_fused_init(&f, &kin, &c, z, &p0), MN_OK);
}

/* counts after t seconds at vx forward: every wheel turns at vx / r */
static void input_at(mn_fused_input_t *in, double vx, double t)
{
    memset(in, 0, sizeof *in);
    for (int i = 0; i < 4; i++) {
        in->odom.counts[i] = (int32_t)lround(vx * t / RAD / RAD_PER_COUNT);
    }
    in->odom.gyro_valid = true;
    in->gyro_dtheta_valid = true;
}

static void test_bad_input_leaves_state_unchanged(void **state)
{
    (void)state;
    setup();
    mn_fused_input_t in;
    input_at(&in, 1.0, 0.01);
    static mn_fused_t before;
    before = f;
    assert_int_equal(mn_fused_update(NULL, &in, 0.01, NULL), MN_ERR_NULL);
    assert_int_equal(mn_fused_update(&f, &in, 0.0, NULL), MN_ERR_RANGE);
    assert_int_equal(mn_fused_update(&f, &in, (mn_real_t)NAN, NULL), MN_ERR_NONFINITE);
    in.gyro_dtheta_rad = (mn_real_t)NAN;
    assert_int_equal(mn_fused_update(&f, &in, 0.01, NULL), MN_ERR_NONFINITE);
    in.gyro_dtheta_rad = 0;
    in.odom.motor_cmd_valid = true;
    in.odom.motor_cmd[2] = 1.5; /* duty out of -1..1 */
    assert_int_equal(mn_fused_update(&f, &in, 0.01, NULL), MN_ERR_RANGE);
    assert_memory_equal(&f, &before, sizeof f);
}

static void test_config_ranges(void **state)
{
    (void)state;
    mn_fused_config_t c;
    const int32_t z[4] = {0, 0, 0, 0};
    const mn_pose2d_t p0 = {0, 0, 0};
    assert_int_equal(mn_kin_init_mecanum(&kin, LX, LY, RAD), MN_OK);
    mn_fused_config_default(&c);
    c.gate_sigmas = 0;
    assert_int_equal(mn_fused_init(&f, &kin, &c, z, &p0), MN_ERR_RANGE);
    mn_fused_config_default(&c);
    c.radius_sigma = -1e-3;
    assert_int_equal(mn_fused_init(&f, &kin, &c, z, &p0), MN_ERR_RANGE);
    mn_fused_config_default(&c);
    c.accel_stuck_updates = 1;
    assert_int_equal(mn_fused_init(&f, &kin, &c, z, &p0), MN_ERR_RANGE);
    mn_fused_config_default(&c);
    c.accel_noise_mps2_rthz = (mn_real_t)INFINITY;
    assert_int_equal(mn_fused_init(&f, &kin, &c, z, &p0), MN_ERR_RANGE);
}

static void test_straight_run_and_covariance(void **state)
{
    (void)state;
    setup();
    mn_fused_input_t in;
    mn_fused_report_t rep;
    for (int k = 1; k <= 200; k++) {
        input_at(&in, 1.0, 0.01 * k);
        assert_int_equal(mn_fused_update(&f, &in, 0.01, &rep), MN_OK);
        assert_int_equal(rep.accel_status, MN_ACCEL_ABSENT);
        assert_int_equal(rep.deweight_mask, 0);
    }
    mn_pose2d_t p;
    mn_real_t cov[6];
    assert_int_equal(mn_fused_get_pose(&f, &p, cov), MN_OK);
    /* 2 s at 1 m/s from rest (the velocity starts at 0: a few mm of lag in the first updates) */
    assert_true(fabs(p.x_m - 2.0) < 5e-3);
    assert_true(fabs(p.y_m) < 1e-6 && fabs(p.theta_rad) < 1e-9);
    assert_true(cov[0] > 0 && cov[3] > 0 && cov[5] > 0);
    for (int i = 0; i < MN_FUSED_N; i++) {
        assert_true(f.P[i][i] >= 0);
        for (int j = 0; j < MN_FUSED_N; j++) {
            assert_true(f.P[i][j] == f.P[j][i]);
        }
    }
}

static void test_accelerometer_faults_are_flags(void **state)
{
    (void)state;
    setup();
    mn_fused_input_t in;
    mn_fused_report_t rep;
    input_at(&in, 0.0, 0.01);
    in.accel_valid = true;
    in.accel_mps2[0] = (mn_real_t)NAN;
    assert_int_equal(mn_fused_update(&f, &in, 0.01, &rep), MN_OK);
    assert_int_equal(rep.accel_status, MN_ACCEL_NONFINITE);
    in.accel_mps2[0] = 19.5; /* >= 98 % of the +-2 g range */
    assert_int_equal(mn_fused_update(&f, &in, 0.01, &rep), MN_OK);
    assert_int_equal(rep.accel_status, MN_ACCEL_SATURATED);
    in.accel_mps2[0] = 11.0;
    in.accel_mps2[1] = 11.0; /* |a| = 15.6 > 15 */
    assert_int_equal(mn_fused_update(&f, &in, 0.01, &rep), MN_OK);
    assert_int_equal(rep.accel_status, MN_ACCEL_IMPLAUSIBLE);
    in.accel_mps2[0] = 0.011;
    in.accel_mps2[1] = -0.02;
    for (int k = 1; k <= 5; k++) {
        assert_int_equal(mn_fused_update(&f, &in, 0.01, &rep), MN_OK);
        assert_int_equal(rep.accel_status, k < 5 ? MN_ACCEL_OK : MN_ACCEL_STUCK);
    }
    in.accel_valid = false;
    assert_int_equal(mn_fused_update(&f, &in, 0.01, &rep), MN_OK);
    assert_int_equal(rep.accel_status, MN_ACCEL_ABSENT);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_bad_input_leaves_state_unchanged),
        cmocka_unit_test(test_config_ranges),
        cmocka_unit_test(test_straight_run_and_covariance),
        cmocka_unit_test(test_accelerometer_faults_are_flags),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
