/* Slip identifier: candidates from the gyro, torque cue, tracking cue, history, no-info fallback,
 * bad input. Wheel speeds are built from the X-layout wheel equations by hand. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <string.h>
#include <math.h>
#include <stdint.h>
#include <cmocka.h>

#include "mecanav/slip_id.h"
#include "est_near.h"

#define LX 0.22
#define LY 0.25
#define RAD 0.0762
#define L (LX + LY)
#define WFREE 52.9

static void wheels(double vx, double vy, double om, double w[4])
{
    w[0] = (vx - vy - L * om) / RAD;
    w[1] = (vx + vy + L * om) / RAD;
    w[2] = (vx + vy - L * om) / RAD;
    w[3] = (vx - vy + L * om) / RAD;
}

static void setup(mn_slip_id_t *sid, mn_kinematics_t *kin)
{
    assert_int_equal(mn_kin_init_mecanum(kin, LX, LY, RAD), MN_OK);
    mn_slip_config_t cfg;
    assert_int_equal(mn_slip_config_default(&cfg), MN_OK);
    assert_int_equal(mn_slip_id_init(sid, kin, &cfg), MN_OK);
}

/* Forward acceleration, wheel k spinning 6 rad/s faster; setpoints lead the ground by 3 rad/s. */
static void accel_obs(mn_slip_obs_t *o, int k, int with_cmd)
{
    double w[4];
    wheels(1.0, 0.0, 0.0, w);
    memset(o, 0, sizeof *o);
    for (int i = 0; i < 4; i++) {
        o->wheel_radps[i] = w[i] + (i == k ? 6.0 : 0.0);
        o->setpoint_radps[i] = w[i] + 3.0;
        o->motor_cmd[i] = o->wheel_radps[i] / WFREE + (i == k ? 0.08 : 0.2);
    }
    o->gyro_valid = true;
    o->gyro_rate_radps = 0;
    o->setpoint_valid = true;
    o->motor_cmd_valid = with_cmd;
}

static void test_no_slip(void **state)
{
    (void)state;
    mn_kinematics_t kin;
    mn_slip_id_t sid;
    setup(&sid, &kin);
    mn_slip_obs_t o;
    accel_obs(&o, -1, 1);
    mn_slip_verdict_t v;
    assert_int_equal(mn_slip_id_update(&sid, &kin, &o, &v), MN_OK);
    assert_int_equal(v.slip_wheel, -1);
    assert_int_equal(v.slip_mask, 0);
    assert_int_equal(v.evidence, MN_SLIP_EV_NONE);
    assert_near(v.chassis.vx_mps, 1.0, 1e-12);
    assert_near(v.residual_radps, 0, 1e-12);
}

static void test_torque_names_each_wheel(void **state)
{
    (void)state;
    const int partner[4] = {3, 2, 1, 0};
    for (int k = 0; k < 4; k++) {
        mn_kinematics_t kin;
        mn_slip_id_t sid;
        setup(&sid, &kin);
        mn_slip_obs_t o;
        accel_obs(&o, k, 1);
        mn_slip_verdict_t v;
        assert_int_equal(mn_slip_id_update(&sid, &kin, &o, &v), MN_OK);
        assert_int_equal(v.candidate_mask, (1 << k) | (1 << partner[k]));
        assert_int_equal(v.slip_wheel, k);
        assert_int_equal(v.evidence, MN_SLIP_EV_TORQUE);
        assert_near(v.slip_radps, 6.0, 1e-9);
        assert_near(v.chassis.vx_mps, 1.0, 1e-9);
        assert_near(v.chassis.vy_mps, 0.0, 1e-9);
        assert_near(v.chassis.omega_radps, 0.0, 1e-9);
    }
}

/* Without motor commands: the slipping wheel is the one nearest its setpoint. */
static void test_tracking_cue(void **state)
{
    (void)state;
    mn_kinematics_t kin;
    mn_slip_id_t sid;
    setup(&sid, &kin);
    mn_slip_obs_t o;
    accel_obs(&o, 1, 0);
    for (int i = 0; i < 4; i++) {
        o.setpoint_radps[i] = o.wheel_radps[i] - (i == 1 ? 6.0 : 0.0) + 5.5; /* FR spun up to ~its setpoint */
    }
    mn_slip_verdict_t v;
    assert_int_equal(mn_slip_id_update(&sid, &kin, &o, &v), MN_OK);
    assert_int_equal(v.slip_wheel, 1);
    assert_int_equal(v.evidence, MN_SLIP_EV_TRACKING);
}

/* History: after a strong decision, ambiguous updates keep the wheel for hold_updates. */
static void test_history(void **state)
{
    (void)state;
    mn_kinematics_t kin;
    mn_slip_id_t sid;
    setup(&sid, &kin);
    mn_slip_obs_t o;
    accel_obs(&o, 3, 1);
    mn_slip_verdict_t v;
    assert_int_equal(mn_slip_id_update(&sid, &kin, &o, &v), MN_OK);
    assert_int_equal(v.slip_wheel, 3);
    assert_int_equal(v.evidence, MN_SLIP_EV_TORQUE);
    /* now nothing but the gyro: ambiguous between RR and FL */
    o.motor_cmd_valid = false;
    o.setpoint_valid = false;
    for (int n = 0; n < sid.cfg.hold_updates; n++) {
        assert_int_equal(mn_slip_id_update(&sid, &kin, &o, &v), MN_OK);
        assert_int_equal(v.slip_wheel, 3);
        assert_int_equal(v.evidence, MN_SLIP_EV_HISTORY);
    }
    assert_int_equal(mn_slip_id_update(&sid, &kin, &o, &v), MN_OK);
    assert_int_equal(v.slip_wheel, -1);
    assert_int_equal(v.evidence, MN_SLIP_EV_NO_INFO);
    /* no-info: least squares translation (error = half the slip effect, hand-derived r s / 4) */
    assert_near(v.chassis.vx_mps, 1.0 + RAD * 6.0 / 4, 1e-9);
    /* reset forgets */
    accel_obs(&o, 3, 1);
    assert_int_equal(mn_slip_id_update(&sid, &kin, &o, &v), MN_OK);
    assert_int_equal(mn_slip_id_reset(&sid), MN_OK);
    o.motor_cmd_valid = false;
    o.setpoint_valid = false;
    assert_int_equal(mn_slip_id_update(&sid, &kin, &o, &v), MN_OK);
    assert_int_equal(v.evidence, MN_SLIP_EV_NO_INFO);
}

/* Both front wheels slip (hard acceleration unloads the front): one wheel per diagonal pair is
 * named and the chassis speed is recovered exactly from the rear wheels and the gyro. */
static void test_two_pairs(void **state)
{
    (void)state;
    mn_kinematics_t kin;
    mn_slip_id_t sid;
    setup(&sid, &kin);
    assert_true(sid.pairwise);
    mn_slip_obs_t o;
    accel_obs(&o, -1, 1);
    double w[4];
    wheels(1.2, 0.3, 0.4, w);
    for (int i = 0; i < 4; i++) {
        o.wheel_radps[i] = w[i] + (i == 0 ? 5.0 : (i == 1 ? 3.0 : 0.0));
        o.setpoint_radps[i] = w[i] + 2.0;
        o.motor_cmd[i] = o.wheel_radps[i] / WFREE + 0.2;
    }
    o.gyro_rate_radps = 0.4;
    mn_slip_verdict_t v;
    assert_int_equal(mn_slip_id_update(&sid, &kin, &o, &v), MN_OK);
    assert_int_equal(v.slip_mask, (1 << 0) | (1 << 1));
    assert_int_equal(v.slip_wheel, 0); /* the larger slip */
    assert_near(v.slip_radps, 5.0, 1e-9);
    assert_near(v.chassis.vx_mps, 1.2, 1e-9);
    assert_near(v.chassis.vy_mps, 0.3, 1e-9);
    assert_near(v.chassis.omega_radps, 0.4, 0);
    /* pair (FL, RR) sees FL's slip as RR - FL translation discrepancy, in wheel units */
    assert_near(fabs(v.pair_discrepancy_radps[0]), 5.0, 1e-9);
    assert_near(fabs(v.pair_discrepancy_radps[1]), 3.0, 1e-9);
}

/* A spin-up: FL and RR are driven in opposite senses, so both hypotheses agree with their
 * torque; the wheel pushed harder is named. */
static void test_torque_magnitude(void **state)
{
    (void)state;
    for (int k = 0; k < 2; k++) {
        const int slipper = k == 0 ? 0 : 3;
        mn_kinematics_t kin;
        mn_slip_id_t sid;
        setup(&sid, &kin);
        mn_slip_obs_t o;
        accel_obs(&o, -1, 1);
        double w[4];
        wheels(0.0, 0.0, 1.0, w); /* w_fl < 0, w_rr > 0 */
        for (int i = 0; i < 4; i++) {
            o.wheel_radps[i] = w[i];
            o.motor_cmd[i] = w[i] / WFREE + (w[i] > 0 ? 0.1 : -0.1);
        }
        /* slip in the sense of the torque: FL more negative, or RR more positive */
        o.wheel_radps[slipper] += slipper == 0 ? -4.0 : 4.0;
        o.motor_cmd[slipper] = o.wheel_radps[slipper] / WFREE + (slipper == 0 ? -0.3 : 0.3);
        o.gyro_rate_radps = 1.0;
        mn_slip_verdict_t v;
        assert_int_equal(mn_slip_id_update(&sid, &kin, &o, &v), MN_OK);
        assert_int_equal(v.slip_wheel, slipper);
        assert_int_equal(v.evidence, MN_SLIP_EV_TORQUE_MAG);
        assert_near(v.chassis.vx_mps, 0, 1e-9);
        assert_near(v.chassis.vy_mps, 0, 1e-9);
    }
}

/* A layout without parallel diagonal pairs: the single-slip rule, where the gyro alone names the
 * wheel (only the triplet without it matches). */
static void test_general_layout_gyro_names_wheel(void **state)
{
    (void)state;
    const mn_wheel_geom_t g[4] = {
        {0.30, 0.21, 0.1, -0.7, 0.05},
        {0.28, -0.26, -0.05, 0.8, 0.06},
        {-0.25, 0.24, 0.0, 0.6, 0.05},
        {-0.31, -0.2, 0.2, -0.75, 0.055},
    };
    mn_kinematics_t kin;
    assert_int_equal(mn_kin_init(&kin, g), MN_OK);
    mn_slip_config_t cfg;
    mn_slip_config_default(&cfg);
    /* this layout is close to an X: FR's and RL's triplets differ by only ~0.026 rad/s under an
     * 8 rad/s slip, so the gyro must be trusted to better than that (an exact gyro here) */
    cfg.gyro_tolerance_radps = 0.01;
    mn_slip_id_t sid;
    assert_int_equal(mn_slip_id_init(&sid, &kin, &cfg), MN_OK);
    assert_false(sid.pairwise);
    const mn_chassis_speeds_t ch = {0.8, -0.3, 0.5};
    for (int k = 0; k < 4; k++) {
        mn_wheel_speeds_t w;
        assert_int_equal(mn_kin_inverse(&kin, &ch, &w), MN_OK);
        mn_slip_obs_t o;
        memset(&o, 0, sizeof o);
        for (int i = 0; i < 4; i++) {
            o.wheel_radps[i] = w.w_radps[i] + (i == k ? 8.0 : 0.0);
        }
        o.gyro_valid = true;
        o.gyro_rate_radps = ch.omega_radps;
        mn_slip_verdict_t v;
        assert_int_equal(mn_slip_id_reset(&sid), MN_OK);
        assert_int_equal(mn_slip_id_update(&sid, &kin, &o, &v), MN_OK);
        assert_int_equal(v.slip_wheel, k);
        assert_int_equal(v.evidence, MN_SLIP_EV_GYRO);
        assert_near(v.chassis.vx_mps, ch.vx_mps, 1e-9);
        assert_near(v.chassis.vy_mps, ch.vy_mps, 1e-9);
        assert_near(v.chassis.omega_radps, ch.omega_radps, 1e-9);
    }
}

static void test_bad_input(void **state)
{
    (void)state;
    mn_kinematics_t kin;
    mn_slip_id_t sid;
    setup(&sid, &kin);
    mn_slip_obs_t o;
    accel_obs(&o, 0, 1);
    mn_slip_verdict_t v, vkeep;
    memset(&v, 0x77, sizeof v);
    vkeep = v;
    mn_slip_id_t keep = sid;
    o.wheel_radps[2] = NAN;
    assert_int_equal(mn_slip_id_update(&sid, &kin, &o, &v), MN_ERR_NONFINITE);
    accel_obs(&o, 0, 1);
    o.motor_cmd[0] = -1.01;
    assert_int_equal(mn_slip_id_update(&sid, &kin, &o, &v), MN_ERR_RANGE);
    accel_obs(&o, 0, 1);
    o.gyro_rate_radps = INFINITY;
    assert_int_equal(mn_slip_id_update(&sid, &kin, &o, &v), MN_ERR_NONFINITE);
    assert_int_equal(mn_slip_id_update(&sid, NULL, &o, &v), MN_ERR_NULL);
    assert_int_equal(mn_slip_id_update(&sid, &kin, NULL, &v), MN_ERR_NULL);
    assert_memory_equal(&sid, &keep, sizeof sid);
    assert_memory_equal(&v, &vkeep, sizeof v);
    mn_slip_config_t cfg;
    mn_slip_config_default(&cfg);
    cfg.gyro_tolerance_radps = -1;
    assert_int_equal(mn_slip_id_init(&sid, &kin, &cfg), MN_ERR_RANGE);
    cfg.gyro_tolerance_radps = NAN;
    assert_int_equal(mn_slip_id_init(&sid, &kin, &cfg), MN_ERR_NONFINITE);
    assert_memory_equal(&sid, &keep, sizeof sid);
    mn_slip_id_t fresh = {0};
    assert_int_equal(mn_slip_id_update(&fresh, &kin, &o, &v), MN_ERR_STATE);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_no_slip),
        cmocka_unit_test(test_torque_names_each_wheel),
        cmocka_unit_test(test_tracking_cue),
        cmocka_unit_test(test_history),
        cmocka_unit_test(test_two_pairs),
        cmocka_unit_test(test_general_layout_gyro_names_wheel),
        cmocka_unit_test(test_torque_magnitude),
        cmocka_unit_test(test_bad_input),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
