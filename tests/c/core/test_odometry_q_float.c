/* The fixed-point twin built as on the ATmega2560 (mn_real_t = float: the scales and thresholds are
 * computed in float at init, the slip ticks' identifier runs in float), on the host, against the
 * float module in the same float build: verdicts, and the pose within the twin's bound (the
 * U_ERR term of test_odometry_q.c) plus the float module's own rounding (float32 position sums:
 * 2^-24 relative per update on |x| + |step|, the carried heading's cos/sin renormalised every 16
 * updates, within 2^-22): the bound of mecanav/odometry_q.h, through the shared differential harness
 * (diff_harness.h). The core sources are compiled into this test with MN_REAL_IS_FLOAT=1. */
#define MN_REAL_IS_FLOAT 1
#include "../../../core/src/mn_types.c"
#include "../../../core/src/kinematics.c"
#include "../../../core/src/slip_id.c"
#include "../../../core/src/odometry.c"
#include "../../../core/src/fixed.c"
#include "../../../core/src/odometry_q.c"

#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <math.h>
#include <cmocka.h>

#include "diff_harness.h"

#define DT 0.01f
#define RPC (2.0 * 3.14159265358979323846 / 30720.0)

/* One run: both modules of the float build on the same updates. */
typedef struct {
    mn_kinematics_t kin;
    mn_odometry_t o;
    mn_odomq_t q;
    mn_odom_input_t fin;
    mn_odomq_input_t qin;
    double ang[4], bound;
    int same, named;
} float_run_t;

/* Update k: an arc at 1.6 m/s turning at 0.8 rad/s, reversing every 600 updates; the FL or RR
 * wheel slips 6 rad/s for 10 updates in every 50; motor duties with a noise of 0.01 from the seed.
 * The pose against the bound of mecanav/odometry_q.h for the float build. */
static void float_step(void *ctx, diff_rng_t *rng, int k, diff_stat_t *st)
{
    float_run_t *c = ctx;
    const double sgn = (k / 600) % 2 ? -1.0 : 1.0;
    const double vx = 1.6 * sgn, vy = 0.3, om = 0.8 * sgn, l = 0.47, r = 0.0762;
    const double w[4] = {(vx - vy - l * om) / r, (vx + vy + l * om) / r, (vx + vy - l * om) / r,
                         (vx - vy + l * om) / r};
    const int slip = (k % 50) < 10 ? ((k / 50) % 2 ? 3 : 0) : -1;
    for (int i = 0; i < 4; i++) {
        c->ang[i] += (w[i] + (i == slip ? 6.0 : 0.0)) * (double)DT;
        c->fin.counts[i] = c->qin.counts[i] = (int32_t)floor(c->ang[i] / RPC);
        c->qin.setpoint_q16radps[i] = (int32_t)lrint(w[i] * 65536.0);
        c->fin.setpoint_radps[i] = mn_q_to_real(c->qin.setpoint_q16radps[i], 16); /* the same setpoint */
        c->qin.motor_cmd_q15[i] = mn_q_duty_q15((float)(w[i] / 52.9 + (i == slip ? 0.2 : 0.0) + 0.01 * diff_uniform(rng)));
        c->fin.motor_cmd[i] = mn_q_to_real(c->qin.motor_cmd_q15[i], 15); /* the same duty */
    }
    c->qin.gyro_q16radps = (int32_t)lrint(om * 65536.0);
    c->fin.gyro_rate_radps = mn_q_to_real(c->qin.gyro_q16radps, 16);
    c->fin.gyro_valid = c->qin.gyro_valid = true;
    c->fin.setpoint_valid = c->qin.setpoint_valid = true;
    c->fin.motor_cmd_valid = c->qin.motor_cmd_valid = true;
    mn_odom_report_t rf;
    mn_odomq_report_t rq;
    assert_int_equal(mn_odom_update(&c->o, &c->fin, DT, &rf), MN_OK);
    assert_int_equal(mn_odomq_update(&c->q, &c->qin, &rq), MN_OK);
    c->same += rq.slip_wheel == rf.slip_wheel && rq.slip_mask == rf.slip_mask && rq.evidence == rf.evidence &&
               rq.triplet_used == rf.triplet_used;
    c->named += rq.slip_mask != 0;
    mn_pose2d_t pf = {0, 0, 0}, pq = {0, 0, 0};
    assert_int_equal(mn_odom_get_pose(&c->o, &pf), MN_OK);
    assert_int_equal(mn_odomq_get_pose(&c->q, &pq), MN_OK);
    const double step = ((double)fabsf(rf.chassis.vx_mps) + (double)fabsf(rf.chassis.vy_mps)) * (double)DT;
    const double mag = fabs((double)pf.x_m) + fabs((double)pf.y_m) + step;
    c->bound += (2.25 / 16384.0) * step + 0.5 / 65536.0 * (rq.slip_mask != 0) + mag * 2.0 * 5.96e-8 + step * 2.4e-7;
    diff_check(st, k, "x m", pq.x_m, pf.x_m, c->bound + 4.0 / 65536.0);
    diff_check(st, k, "y m", pq.y_m, pf.y_m, c->bound + 4.0 / 65536.0);
}

static void run(uint8_t mode)
{
    static float_run_t c;
    memset(&c, 0, sizeof c);
    mn_odom_config_t cfg;
    assert_int_equal(mn_kin_init_mecanum(&c.kin, 0.22f, 0.25f, 0.0762f), MN_OK);
    assert_int_equal(mn_odom_config_default(&cfg), MN_OK);
    cfg.mode = mode;
    const int32_t c0[4] = {0, 0, 0, 0};
    const mn_pose2d_t p0 = {0, 0, 0};
    assert_int_equal(mn_odom_init(&c.o, &c.kin, &cfg, c0, &p0), MN_OK);
    assert_int_equal(mn_odomq_init(&c.q, &c.kin, &cfg, c0, &p0, DT), MN_OK);
    const int n = 3000;
    char name[40];
    snprintf(name, sizeof name, "odomq float build, mode %u", mode);
    diff_run(name, 5u + mode, n, float_step, &c);
    printf("float build, mode %u: verdicts equal on %.2f %% (%d named), pose bound at the end %.3g m\n", mode,
           100.0 * c.same / n, c.named, c.bound);
    assert_true(c.same * 100 >= 99 * n);
    if (mode >= MN_ODOM_PAPER_TRIPLET) {
        assert_true(c.named > n / 10);
    }
}

static void test_float_build_modes(void **state)
{
    (void)state;
    for (uint8_t m = 0; m < MN_ODOM_MODE_COUNT; m++) {
        run(m);
    }
}

/* mn_q_duty_q15 from the float's bits (the AVR path) against trunc(duty 2^15) saturated to
 * +-32767, NaN -> 0, on every float32 exponent and random mantissas. */
static void test_duty_q15_float_bits(void **state)
{
    (void)state;
    diff_rng_t rng = diff_rng(11);
    for (uint32_t e = 0; e < 256; e++) {
        for (int k = 0; k < 400; k++) {
            const uint32_t bits = ((uint32_t)(k & 1) << 31) | (e << 23) | (diff_next(&rng) & 0x7FFFFFu);
            float u;
            memcpy(&u, &bits, sizeof u);
            int16_t want = 0;
            if (!isnan(u)) {
                const double t = trunc((double)u * 32768.0);
                want = (int16_t)(t > 32767.0 ? 32767 : (t < -32767.0 ? -32767 : t));
            }
            assert_int_equal(mn_q_duty_q15(u), want);
        }
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_float_build_modes),
        cmocka_unit_test(test_duty_q15_float_bits),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
