/* The odometry and identifier compiled as on the microcontrollers (mn_real_t = float), on the host:
 * the float series, the carried heading cosine/sine and its renormalisation must keep a long run
 * on the closed-form arc. The core sources are compiled into this test with MN_REAL_IS_FLOAT=1
 * (the mecanav_core library linked to every test is the double build; nothing is taken from it). */
#define MN_REAL_IS_FLOAT 1
#include "../../../core/src/mn_types.c"
#include "../../../core/src/kinematics.c"
#include "../../../core/src/slip_id.c"
#include "../../../core/src/odometry.c"

#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <string.h>
#include <math.h>
#include <cmocka.h>

#include "est_near.h"

_Static_assert(sizeof(mn_real_t) == sizeof(float), "this test must build the float core");

#define LX 0.22
#define LY 0.25
#define RAD 0.0762

/* 10 minutes at 100 Hz of a constant twist built from integer counts: the pose must stay on the
 * closed-form circle (hand-derived twist, as in test_odometry.c) to float accuracy. */
static void test_long_arc_float(void **state)
{
    (void)state;
    mn_kinematics_t kin;
    assert_int_equal(mn_kin_init_mecanum(&kin, (float)LX, (float)LY, (float)RAD), MN_OK);
    mn_odom_config_t cfg;
    mn_odom_config_default(&cfg);
    const double rpc = 2 * EST_PI / 30720.0, dt = 0.01;
    const int32_t d[4] = {100, 300, 80, 320}; /* consistent: 100 + 300 = 80 + 320 */
    double w[4];
    for (int i = 0; i < 4; i++) {
        w[i] = d[i] * rpc / dt;
    }
    const double L = LX + LY;
    const double vx = RAD * (w[0] + w[1] + w[2] + w[3]) / 4;
    const double vy = RAD * (-w[0] + w[1] + w[2] - w[3]) / 4;
    const double om = RAD * (-w[0] + w[1] - w[2] + w[3]) / (4 * L);
    for (uint8_t mode = 0; mode < MN_ODOM_MODE_COUNT; mode++) {
        cfg.mode = mode;
        mn_odometry_t o;
        int32_t c[4] = {0, 0, 0, 0};
        const mn_pose2d_t p0 = {0, 0, 0};
        assert_int_equal(mn_odom_init(&o, &kin, &cfg, c, &p0), MN_OK);
        mn_odom_input_t in;
        memset(&in, 0, sizeof in);
        in.gyro_valid = true;
        in.gyro_rate_radps = (float)om;
        const int n = 60000;
        for (int k = 1; k <= n; k++) {
            for (int i = 0; i < 4; i++) {
                c[i] += d[i];
                in.counts[i] = c[i];
            }
            assert_int_equal(mn_odom_update(&o, &in, (float)dt, NULL), MN_OK);
        }
        const double t = n * dt, a = om * t;
        const double x = (vx * sin(a) - vy * (1 - cos(a))) / om;
        const double y = (vx * (1 - cos(a)) + vy * sin(a)) / om;
        /* a circle of radius |v|/omega ~ 3.4 m driven for ~1400 m: within 0.1 mm */
        assert_near(o.pose.x_m, x, 1e-4);
        assert_near(o.pose.y_m, y, 1e-4);
        assert_near(remainder((double)o.pose.theta_rad - a, 2 * EST_PI), 0, 5e-5); /* gyro input in float: 3e-8 relative */
        /* the carried cosine/sine still describe the heading */
        assert_near(o.heading_cs[0], cos(o.pose.theta_rad), 1e-3);
        assert_near(o.heading_cs[1], sin(o.pose.theta_rad), 1e-3);
        assert_near(o.heading_cs[0] * o.heading_cs[0] + o.heading_cs[1] * o.heading_cs[1], 1, 1e-5);
    }
}

/* The identifier in float names the slipping wheel as in double. */
static void test_identifier_float(void **state)
{
    (void)state;
    mn_kinematics_t kin;
    assert_int_equal(mn_kin_init_mecanum(&kin, (float)LX, (float)LY, (float)RAD), MN_OK);
    mn_odom_config_t cfg;
    mn_odom_config_default(&cfg);
    const int partner[4] = {3, 2, 1, 0};
    for (int k = 0; k < 4; k++) {
        mn_odometry_t o;
        int32_t c[4] = {0, 0, 0, 0};
        const mn_pose2d_t p0 = {0, 0, 0};
        assert_int_equal(mn_odom_init(&o, &kin, &cfg, c, &p0), MN_OK);
        mn_odom_input_t in;
        memset(&in, 0, sizeof in);
        /* 1.5 m/s forward, accelerating; wheel k spins ~8 rad/s faster (390 counts / 10 ms) */
        for (int i = 0; i < 4; i++) {
            const double wg = 1.5 / RAD;
            in.counts[i] = (int32_t)lround(wg * 0.01 / (2 * EST_PI / 30720.0)) + (i == k ? 390 : 0);
            in.setpoint_radps[i] = (float)(wg + 2.0);
            in.motor_cmd[i] = (float)(wg / 52.9 + 0.2);
        }
        in.gyro_valid = in.setpoint_valid = in.motor_cmd_valid = true;
        mn_odom_report_t rep;
        assert_int_equal(mn_odom_update(&o, &in, 0.01f, &rep), MN_OK);
        assert_int_equal(rep.slip_wheel, k);
        assert_int_equal(rep.slip_mask, 1 << k);
        assert_true(fabs(rep.gyro_mismatch_radps[k]) < 1e-4 && fabs(rep.gyro_mismatch_radps[partner[k]]) < 1e-4);
        assert_near(rep.chassis.vx_mps, 1.5, 2e-3);
        assert_near(rep.chassis.vy_mps, 0, 2e-3);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_long_arc_float),
        cmocka_unit_test(test_identifier_float),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
