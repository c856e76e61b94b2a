/* The SIL runs the firmware's numbers: the slaves' PI (firmware/slave/slave_config.h), the
 * master's position-loop gains, tolerances, wheel limit, power-up speed limits and calibration
 * time (firmware/master/master_config.h), the loop rates and the link baud (hal/pins.h) equal
 * what mns_config_default() gives the SIL. Both sides take them from robots/controller.toml
 * through mecanav/tuning.h; tests/python/test_tuning.py checks that header against the TOML. The
 * feedforward is checked from two sources: the firmware's from the robot file's free speed
 * (generator), the SIL's from the plant's default motor and gear parameters (plant_params.c). */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <math.h>
#include <cmocka.h>

#include "mecanav/sil.h"
#include "master_config.h"
#include "slave_config.h"

/* the firmware holds float: compare the SIL's double at float precision */
static void assert_same(double sil, double fw, const char *what)
{
    if (!(fabs(sil - fw) <= 1e-6 * fmax(1.0, fabs(sil)))) {
        fail_msg("%s: SIL %.9g, firmware %.9g", what, sil, fw);
    }
}

static void test_wheel_loop(void **state)
{
    (void)state;
    mns_config_t c;
    assert_int_equal(mns_config_default(&c), MN_OK);
    mn_pid_config_t fw;
    slv_pid_config(&fw);
    const mn_pid_config_t *s = &c.gains.rpm_nested;
    assert_same(s->kp, fw.kp, "kp");
    assert_same(s->ki, fw.ki, "ki");
    assert_same(s->kd, fw.kd, "kd");
    assert_same(s->kff, fw.kff, "kff");
    assert_same(s->integral_max, fw.integral_max, "integral_max");
    assert_same(s->out_min, fw.out_min, "out_min");
    assert_same(s->out_max, fw.out_max, "out_max");
    assert_same(s->slew_per_s, fw.slew_per_s, "slew_per_s");
    assert_same(s->kfriction, fw.kfriction, "kfriction");
    assert_same(s->d_filter_tau_s, fw.d_filter_tau_s, "d_filter_tau_s");
    /* kff is 1/free speed: 7580 rpm / 15 = 52.92 rad/s for the reference robot */
    assert_same(fw.kff, MN_TUNE_WHEEL_LOOP_KFF_FREE_SPEED_SHARE / (7580.0 / 15.0 * 6.283185307179586 / 60.0), "kff value");
    assert_int_equal(c.rpm_hz, HAL_SLV_TICK_HZ);
    assert_int_equal(c.uart_baud, HAL_SLV_UART_BAUD);
}

static void test_position_loop(void **state)
{
    (void)state;
    mns_config_t c;
    assert_int_equal(mns_config_default(&c), MN_OK);
    assert_same(c.gains.k_pos_per_s, MST_K_POS_PER_S, "k_pos_per_s");
    assert_same(c.gains.k_cross_per_s, MST_K_CROSS_PER_S, "k_cross_per_s");
    assert_same(c.gains.k_heading_per_s, MST_K_HEADING_PER_S, "k_heading_per_s");
    assert_same(c.gains.corner_max_rad, MST_CORNER_MAX_RAD, "corner_max_rad");
    assert_same(c.gains.wheel_max_radps, MST_WHEEL_MAX_RADPS, "wheel_max_radps");
    assert_same(c.tolerance_m, MST_POS_TOL_M, "pos_tol_m");
    assert_same(c.heading_tolerance_rad, MST_HEADING_TOL_RAD, "heading_tol_rad");
    assert_same(c.gyro_cal_s, MST_GYRO_CAL_S, "gyro_calibration_s");
    assert_int_equal(c.position_hz, HAL_MST_TICK_HZ);
    assert_int_equal(c.uart_baud, HAL_MST_SLAVE_BAUD);
    /* the wheel limit leaves the RPM loop headroom below the free speed */
    assert_true((double)MST_WHEEL_MAX_RADPS < (double)SLV_WHEEL_FREE_RADPS);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_wheel_loop),
        cmocka_unit_test(test_position_loop),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
