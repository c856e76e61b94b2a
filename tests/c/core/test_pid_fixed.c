/* Integer wheel-speed PID (pid_fixed.h): each term against a hand calculation in output units
 * (PWM counts of 1/800 duty), limits, anti-windup, bad input, and agreement with the float PID
 * of pid.h on random sequences to the quantisation. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdlib.h>
#include <string.h>
#include <math.h>
#include <cmocka.h>

#include "mecanav/pid.h"
#include "mecanav/pid_fixed.h"

#define DT 0.001
/* input unit 0.01 rad/s, output unit 1/800 duty, inputs up to +-55 rad/s */
static const mn_pidq_scale_t SCALE = {0.01, 1.0 / 800.0, 5500};

static mn_pid_config_t base_cfg(void)
{
    mn_pid_config_t c;
    memset(&c, 0, sizeof c);
    c.out_min = -1;
    c.out_max = 1;
    c.integral_max = 1;
    return c;
}

static int32_t qstep(mn_pidq_t *q, int32_t sp, int32_t meas)
{
    int32_t u = -99999;
    assert_int_equal(mn_pidq_step(q, sp, meas, &u), MN_OK);
    return u;
}

static void test_proportional(void **state)
{
    (void)state;
    mn_pid_config_t c = base_cfg();
    c.kp = 0.04;
    mn_pidq_t q;
    assert_int_equal(mn_pidq_init(&q, &c, DT, &SCALE), MN_OK);
    /* e = 20 - 15 = 5 rad/s -> 0.04 * 5 = 0.2 duty = 160 counts */
    assert_int_equal(qstep(&q, 2000, 1500), 160);
    /* e = -2.5 rad/s -> -0.1 duty = -80 counts */
    assert_int_equal(qstep(&q, 1000, 1250), -80);
    /* clamp: e = 50 rad/s -> 2 duty, clamped to 1 = 800 counts */
    assert_int_equal(qstep(&q, 5000, 0), 800);
}

static void test_integral_ramp_and_clamp(void **state)
{
    (void)state;
    mn_pid_config_t c = base_cfg();
    c.ki = 0.5;
    c.integral_max = 0.3;
    mn_pidq_t q;
    assert_int_equal(mn_pidq_init(&q, &c, DT, &SCALE), MN_OK);
    int32_t u = 0;
    /* constant e = 10 rad/s: I(n) = n * 0.5 * 0.001 * 10 duty = 0.005 n duty = 4 n counts */
    for (int n = 1; n <= 50; n++) {
        u = qstep(&q, 1000, 0);
        assert_true(abs(u - 4 * n) <= 1);
    }
    /* clamped at 0.3 duty = 240 counts from n = 60 on */
    for (int n = 51; n <= 100; n++) {
        u = qstep(&q, 1000, 0);
    }
    assert_int_equal(u, 240);
}

static void test_feedforward_friction(void **state)
{
    (void)state;
    mn_pid_config_t c = base_cfg();
    c.kff = 0.02;
    c.kfriction = 0.05;
    c.friction_deadband_radps = 0.5;
    mn_pidq_t q;
    assert_int_equal(mn_pidq_init(&q, &c, DT, &SCALE), MN_OK);
    /* 0.02 * 25 + 0.05 = 0.55 duty = 440 counts */
    assert_int_equal(qstep(&q, 2500, 2500), 440);
    /* inside the deadband: 0.02 * 0.3 = 0.006 duty = 4.8 -> 5 counts */
    assert_int_equal(qstep(&q, 30, 30), 5);
    /* negative: -(0.02 * 10 + 0.05) = -0.25 duty = -200 counts */
    assert_int_equal(qstep(&q, -1000, -1000), -200);
}

static void test_derivative_on_measurement(void **state)
{
    (void)state;
    mn_pid_config_t c = base_cfg();
    c.kd = 0.00004;
    mn_pidq_t q;
    assert_int_equal(mn_pidq_init(&q, &c, DT, &SCALE), MN_OK);
    assert_int_equal(qstep(&q, 1000, 500), 0); /* first step: no derivative */
    /* measurement +1 rad/s in 1 ms: D = -0.00004 * 1 / 0.001 = -0.04 duty = -32 counts */
    assert_int_equal(qstep(&q, 1000, 600), -32);
    /* setpoint jump, measurement unchanged: no kick */
    assert_int_equal(qstep(&q, 3000, 600), 0);
}

static void test_slew_limit(void **state)
{
    (void)state;
    mn_pid_config_t c = base_cfg();
    c.kp = 0.04;
    c.slew_per_s = 10; /* 0.01 duty per 1 ms step = 8 counts */
    mn_pidq_t q;
    assert_int_equal(mn_pidq_init(&q, &c, DT, &SCALE), MN_OK);
    for (int n = 1; n <= 10; n++) {
        assert_int_equal(qstep(&q, 5000, 0), 8 * n);
    }
    assert_int_equal(mn_pidq_reset(&q, 400), MN_OK);
    assert_int_equal(qstep(&q, 0, 0), 392); /* from 400 counts towards 0 */
}

static void test_anti_windup(void **state)
{
    (void)state;
    mn_pid_config_t c = base_cfg();
    c.ki = 1;
    c.integral_max = 4; /* (the Q16 bound: 4 duty = 3200 counts < 4096) */
    c.out_max = 0.5;
    mn_pidq_t q;
    assert_int_equal(mn_pidq_init(&q, &c, DT, &SCALE), MN_OK);
    for (int n = 0; n < 2000; n++) {
        (void)qstep(&q, 1000, 0); /* e = 10 rad/s for 2 s: 4 duty (the clamp) without the rule */
    }
    assert_int_equal(qstep(&q, 1000, 0), 400);
    /* error reverses: the output leaves the limit at once (0.5 - 1 * 0.001 * 1 = 0.499 duty) */
    assert_int_equal(qstep(&q, 0, 100), 399);
}

static void test_agrees_with_float_pid(void **state)
{
    (void)state;
    mn_pid_config_t c = base_cfg();
    c.kp = 0.04;
    c.ki = 0.6;
    c.kd = 0.00002;
    c.kff = 1.0 / 52.9;
    c.kfriction = 0.02;
    c.friction_deadband_radps = 0.2;
    c.integral_max = 0.5;
    c.slew_per_s = 20;
    mn_pidq_t q;
    mn_pid_t f;
    assert_int_equal(mn_pidq_init(&q, &c, DT, &SCALE), MN_OK);
    assert_int_equal(mn_pid_init(&f, &c), MN_OK);
    srand(12345);
    int32_t sp = 0, meas = 0;
    int worst = 0;
    for (int n = 0; n < 5000; n++) {
        if (n % 250 == 0) {
            sp = rand() % 8001 - 4000; /* +-40 rad/s */
        }
        meas += (sp - meas) / 20 + rand() % 41 - 20; /* a lagging, noisy measurement */
        mn_real_t uf = 0;
        assert_int_equal(mn_pid_step(&f, sp * 0.01, meas * 0.01, DT, &uf), MN_OK);
        int32_t uq = qstep(&q, sp, meas);
        int diff = abs(uq - (int)lround(uf * 800));
        if (diff > worst) {
            worst = diff;
        }
    }
    /* output rounding (0.5 count) + gain rounding (< 2^-16 count per unit) integrated */
    assert_true(worst <= 1);
}

static void test_bad_input(void **state)
{
    (void)state;
    mn_pid_config_t c = base_cfg();
    c.kp = 0.04;
    mn_pidq_t q, before;
    assert_int_equal(mn_pidq_init(NULL, &c, DT, &SCALE), MN_ERR_NULL);
    assert_int_equal(mn_pidq_init(&q, &c, DT, NULL), MN_ERR_NULL);
    assert_int_equal(mn_pidq_init(&q, &c, NAN, &SCALE), MN_ERR_NONFINITE);
    assert_int_equal(mn_pidq_init(&q, &c, 0, &SCALE), MN_ERR_RANGE);
    mn_pidq_scale_t bad = SCALE;
    bad.input_max = 0;
    assert_int_equal(mn_pidq_init(&q, &c, DT, &bad), MN_ERR_RANGE);
    mn_pid_config_t big = c;
    big.kp = 1000; /* 1000 * 0.01 * 800 * 65536 * 11000 overflows 2^28 */
    assert_int_equal(mn_pidq_init(&q, &big, DT, &SCALE), MN_ERR_RANGE);
    mn_pid_config_t tiny = c;
    tiny.ki = 1e-9; /* rounds to 0 in Q16 */
    assert_int_equal(mn_pidq_init(&q, &tiny, DT, &SCALE), MN_ERR_RANGE);
    mn_pid_config_t filt = c;
    filt.kd = 0.001;
    filt.d_filter_tau_s = 0.01; /* no derivative filter in fixed point */
    assert_int_equal(mn_pidq_init(&q, &filt, DT, &SCALE), MN_ERR_RANGE);
    mn_pid_config_t neg = c;
    neg.kp = -1;
    assert_int_equal(mn_pidq_init(&q, &neg, DT, &SCALE), MN_ERR_RANGE);

    assert_int_equal(mn_pidq_init(&q, &c, DT, &SCALE), MN_OK);
    (void)qstep(&q, 100, 50);
    memcpy(&before, &q, sizeof q);
    int32_t u = 12345;
    assert_int_equal(mn_pidq_step(&q, 5501, 0, &u), MN_ERR_RANGE);
    assert_int_equal(mn_pidq_step(&q, 0, -5501, &u), MN_ERR_RANGE);
    assert_int_equal(mn_pidq_step(&q, 0, 0, NULL), MN_ERR_NULL);
    assert_int_equal(u, 12345);
    assert_memory_equal(&before, &q, sizeof q);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_proportional),
        cmocka_unit_test(test_integral_ramp_and_clamp),
        cmocka_unit_test(test_feedforward_friction),
        cmocka_unit_test(test_derivative_on_measurement),
        cmocka_unit_test(test_slew_limit),
        cmocka_unit_test(test_anti_windup),
        cmocka_unit_test(test_agrees_with_float_pid),
        cmocka_unit_test(test_bad_input),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
