/* The identities and shortcuts the fast odometry path relies on (docs/derivations/odometry.md,
 * docs/derivations/slip.md), each checked against its direct definition:
 *   - comparisons on the floats' bits (core/src/odom_common.h) agree with the C comparisons;
 *   - a diagonal pair's discrepancy d = (b_j - lambda b_i), b = w - inv[.][2] g, equals
 *     c (omega_k - g) with omega_k the explicit triplet solution (mn_kin_forward_triplet) of the
 *     triplet k that excludes a wheel of the other pair, on random parallel-pair layouts;
 *   - the odometry's slip-id translation (least squares from the counts when nothing is named)
 *     equals the identifier's own pair solution and the hand-derived X-layout forward kinematics;
 *   - the carried heading step h + i d u equals (cos, sin) of the summed heading. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <string.h>
#include <math.h>
#include <float.h>
#include <stdint.h>
#include <stdlib.h>
#include <cmocka.h>

#include "mecanav/odometry.h"
#include "../../../core/src/odom_common.h"
#include "est_near.h"

#define LX 0.22
#define LY 0.25
#define RAD 0.0762
#define RAD_PER_COUNT (2.0 * EST_PI / (512.0 * 4.0 * 15.0))

static double urand(double lo, double hi)
{
    return lo + (hi - lo) * ((double)rand() / (double)RAND_MAX);
}

static void test_bit_compares(void **state)
{
    (void)state;
    const double v[] = {0.0, -0.0, 1.0, -1.0, 0.5, -0.5, 1e-300, -1e-300, DBL_MIN / 4, -DBL_MIN / 4, DBL_MAX, -DBL_MAX,
                        3.14159, -3.14159, 1e-5, 1.0000000001, -0.9999999999, INFINITY, -INFINITY};
    const int n = (int)(sizeof v / sizeof v[0]);
    for (int i = 0; i < n; i++) {
        for (int j = 0; j < n; j++) {
            assert_int_equal(mn__lt(v[i], v[j]), v[i] < v[j]);
            if (v[j] >= 0 && isfinite(v[j])) {
                assert_int_equal(mn__abs_gt(v[i], v[j]), fabs(v[i]) > v[j]);
            }
        }
    }
    assert_true(mn__abs_gt(NAN, 1.0));
    assert_true(mn__abs_gt(-NAN, 0.0));
    for (int k = 0; k < 2000; k++) {
        double a = urand(-10, 10) * pow(10, (int)urand(-5, 5)), b = urand(-10, 10) * pow(10, (int)urand(-5, 5));
        assert_int_equal(mn__lt(a, b), a < b);
        assert_int_equal(mn__abs_gt(a, fabs(b)), fabs(a) > fabs(b));
    }
}

/* A layout with two parallel diagonal pairs: mecanum wheels with the X roller pattern at random
 * contact points and radii (the pairs' translation rows differ by the ratio of the radii). */
static void random_pair_layout(mn_wheel_geom_t g[4])
{
    const double q = EST_PI / 4;
    const double sx[4] = {1, 1, -1, -1}, sy[4] = {1, -1, 1, -1}, gam[4] = {-q, q, q, -q};
    for (int i = 0; i < 4; i++) {
        g[i].x_m = sx[i] * urand(0.1, 0.4);
        g[i].y_m = sy[i] * urand(0.1, 0.4);
        g[i].drive_angle_rad = 0;
        g[i].roller_angle_rad = gam[i];
        g[i].radius_m = urand(0.04, 0.09);
    }
}

static void test_pair_discrepancy_identity(void **state)
{
    (void)state;
    srand(7);
    for (int trial = 0; trial < 200; trial++) {
        mn_wheel_geom_t g[4];
        mn_kinematics_t kin;
        if (trial == 0) {
            assert_int_equal(mn_kin_init_mecanum(&kin, LX, LY, RAD), MN_OK);
        } else {
            random_pair_layout(g);
            assert_int_equal(mn_kin_init(&kin, g), MN_OK);
        }
        mn_slip_config_t cfg;
        mn_slip_config_default(&cfg);
        mn_slip_id_t sid;
        assert_int_equal(mn_slip_id_init(&sid, &kin, &cfg), MN_OK);
        assert_true(sid.pairwise);
        assert_true(sid.pair_tri[0] >= 0 && sid.pair_tri[1] >= 0);
        mn_slip_obs_t o;
        memset(&o, 0, sizeof o);
        mn_wheel_speeds_t w;
        for (int i = 0; i < 4; i++) {
            w.w_radps[i] = o.wheel_radps[i] = urand(-30, 30); /* inconsistent on purpose */
        }
        o.gyro_valid = true;
        o.gyro_rate_radps = urand(-3, 3);
        mn_slip_verdict_t v;
        assert_int_equal(mn_slip_id_update(&sid, &kin, &o, &v), MN_OK);
        for (int p = 0; p < 2; p++) {
            const int i = sid.pair[p][0], j = sid.pair[p][1];
            /* direct definition: the translation parts b of the pair's wheels must agree */
            const double lambda = kin.inv[j][0] / kin.inv[i][0];
            assert_near(kin.inv[j][1], lambda * kin.inv[i][1], 1e-9 * fabs(kin.inv[j][1]) + 1e-12);
            const double bi = w.w_radps[i] - kin.inv[i][2] * o.gyro_rate_radps;
            const double bj = w.w_radps[j] - kin.inv[j][2] * o.gyro_rate_radps;
            const double d_direct = bj - lambda * bi;
            assert_near(v.pair_discrepancy_radps[p], d_direct, 1e-9 * (1 + fabs(d_direct)));
            /* the identity with the explicit triplet (all but a wheel m of the other pair) */
            const double c = kin.inv[j][2] - lambda * kin.inv[i][2];
            for (int q = 0; q < 2; q++) {
                const int m = sid.pair[1 - p][q];
                mn_chassis_speeds_t ch;
                assert_int_equal(mn_kin_forward_triplet(&kin, &w, (uint8_t)m, &ch), MN_OK);
                assert_near(c * (ch.omega_radps - o.gyro_rate_radps), d_direct, 1e-9 * (1 + fabs(d_direct)));
            }
        }
    }
}

/* Slip-id mode: the translation the odometry integrates equals the identifier's pair solution
 * (mn_slip_id_update on the same wheel speeds) and, without slip, the hand-derived least squares. */
static void test_slip_mode_translation(void **state)
{
    (void)state;
    mn_kinematics_t kin;
    assert_int_equal(mn_kin_init_mecanum(&kin, LX, LY, RAD), MN_OK);
    mn_odom_config_t cfg;
    mn_odom_config_default(&cfg);
    cfg.mode = MN_ODOM_SLIP_ID;
    int32_t counts[4] = {100, -200, 300, 4000};
    const mn_pose2d_t p0 = {0, 0, 0};
    mn_odometry_t odo;
    assert_int_equal(mn_odom_init(&odo, &kin, &cfg, counts, &p0), MN_OK);
    mn_slip_id_t sid;
    assert_int_equal(mn_slip_id_init(&sid, &kin, &cfg.slip), MN_OK);
    assert_true(sid.pair_ls);
    const double dt = 0.01;
    srand(11);
    int named = 0, unnamed = 0;
    for (int k = 0; k < 400; k++) {
        /* a consistent motion (d0 + d1 = d2 + d3) plus, every third step, one wheel slipping */
        int32_t a = (int32_t)urand(-1500, 1500), b = (int32_t)urand(-1500, 1500), c = (int32_t)urand(-300, 300);
        int32_t d[4] = {a - b - c, a + b + c, a + b - c, a - b + c};
        const int slip = k % 3 == 0 ? k % 4 : -1;
        if (slip >= 0) {
            d[slip] += (int32_t)urand(150, 400) * (k % 2 ? 1 : -1);
        }
        mn_odom_input_t in;
        memset(&in, 0, sizeof in);
        double w[4];
        for (int i = 0; i < 4; i++) {
            counts[i] += d[i];
            in.counts[i] = counts[i];
            w[i] = d[i] * RAD_PER_COUNT / dt;
            /* tracking cue: the slipping wheel is at its setpoint, the others lag it by 2 rad/s */
            in.setpoint_radps[i] = w[i] + (i == slip ? 0 : 2.0);
        }
        in.setpoint_valid = true;
        /* the gyro reads the consistent part's rotation */
        const double om = RAD * (4.0 * c) / (4 * (LX + LY)) * RAD_PER_COUNT / dt;
        in.gyro_valid = true;
        in.gyro_rate_radps = om;
        mn_odom_report_t rep;
        assert_int_equal(mn_odom_update(&odo, &in, dt, &rep), MN_OK);
        mn_slip_obs_t o;
        memset(&o, 0, sizeof o);
        for (int i = 0; i < 4; i++) {
            o.wheel_radps[i] = w[i];
            o.setpoint_radps[i] = in.setpoint_radps[i];
        }
        o.setpoint_valid = true;
        o.gyro_valid = true;
        o.gyro_rate_radps = om;
        o.dt_s = dt;
        mn_slip_verdict_t v;
        assert_int_equal(mn_slip_id_update(&sid, &kin, &o, &v), MN_OK);
        assert_int_equal(rep.slip_wheel, v.slip_wheel);
        assert_int_equal(rep.slip_mask, v.slip_mask);
        assert_near(rep.chassis.vx_mps, v.chassis.vx_mps, 1e-9);
        assert_near(rep.chassis.vy_mps, v.chassis.vy_mps, 1e-9);
        assert_near(rep.chassis.omega_radps, om, 1e-12);
        if (v.slip_wheel < 0) {
            unnamed++;
            assert_near(rep.chassis.vx_mps, RAD * (w[0] + w[1] + w[2] + w[3]) / 4, 1e-9);
            assert_near(rep.chassis.vy_mps, RAD * (-w[0] + w[1] + w[2] - w[3]) / 4, 1e-9);
        } else {
            named++;
        }
    }
    assert_true(named > 50 && unnamed > 50);
}

/* The carried heading: after many steps of random heading changes (series and trig branches),
 * (cos, sin) carried by the step h + i d u matches cos, sin of the summed heading. */
static void test_heading_step(void **state)
{
    (void)state;
    srand(3);
    mn_pose2d_t p = {0, 0, 0.3};
    double sum = 0.3;
    mn_kinematics_t kin;
    assert_int_equal(mn_kin_init_mecanum(&kin, LX, LY, RAD), MN_OK);
    mn_odom_config_t cfg;
    mn_odom_config_default(&cfg);
    cfg.mode = MN_ODOM_LSQ_GYRO;
    int32_t counts[4] = {0, 0, 0, 0};
    mn_odometry_t odo;
    assert_int_equal(mn_odom_init(&odo, &kin, &cfg, counts, &p), MN_OK);
    for (int k = 0; k < 3000; k++) {
        mn_odom_input_t in;
        memset(&in, 0, sizeof in);
        in.gyro_valid = true;
        const double dt = 0.01;
        in.gyro_rate_radps = (k % 7 == 0) ? urand(-60, 60) : urand(-4, 4); /* some |d| > 0.25 rad */
        sum += in.gyro_rate_radps * dt;
        assert_int_equal(mn_odom_update(&odo, &in, dt, NULL), MN_OK);
    }
    assert_near(odo.heading_cs[0], cos(sum), 1e-9);
    assert_near(odo.heading_cs[1], sin(sum), 1e-9);
    assert_near(odo.pose.theta_rad, remainder(sum, 2 * EST_PI), 1e-9);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_bit_compares),
        cmocka_unit_test(test_pair_discrepancy_identity),
        cmocka_unit_test(test_slip_mode_translation),
        cmocka_unit_test(test_heading_step),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
