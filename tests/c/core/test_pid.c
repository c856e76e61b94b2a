/* Wheel-speed PID: each term against a hand calculation, limits, anti-windup, bad input, and a
 * closed loop on a first-order motor model. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <string.h>
#include <math.h>
#include <stdlib.h>
#include <cmocka.h>

#include "mecanav/pid.h"
#include "est_near.h"

static mn_pid_config_t base_cfg(void)
{
    mn_pid_config_t c;
    memset(&c, 0, sizeof c);
    c.out_min = -1;
    c.out_max = 1;
    c.integral_max = 1;
    return c;
}

static mn_real_t step(mn_pid_t *pid, mn_real_t sp, mn_real_t meas, mn_real_t dt)
{
    mn_real_t u = -99;
    assert_int_equal(mn_pid_step(pid, sp, meas, dt, &u), MN_OK);
    return u;
}

static void test_config_validation(void **state)
{
    (void)state;
    mn_pid_t pid;
    mn_pid_config_t c = base_cfg();
    assert_int_equal(mn_pid_init(NULL, &c), MN_ERR_NULL);
    assert_int_equal(mn_pid_init(&pid, NULL), MN_ERR_NULL);
    c.kp = -0.1;
    assert_int_equal(mn_pid_init(&pid, &c), MN_ERR_RANGE);
    c = base_cfg();
    c.ki = NAN;
    assert_int_equal(mn_pid_init(&pid, &c), MN_ERR_NONFINITE);
    c = base_cfg();
    c.slew_per_s = INFINITY;
    assert_int_equal(mn_pid_init(&pid, &c), MN_ERR_NONFINITE);
    c = base_cfg();
    c.out_min = 1;
    c.out_max = 1;
    assert_int_equal(mn_pid_init(&pid, &c), MN_ERR_RANGE);
    c = base_cfg();
    c.integral_max = -1;
    assert_int_equal(mn_pid_init(&pid, &c), MN_ERR_RANGE);
    c = base_cfg();
    c.d_filter_tau_s = -0.01;
    assert_int_equal(mn_pid_check_config(&c), MN_ERR_RANGE);

    /* Bad gains on a running controller: error, previous configuration kept. */
    c = base_cfg();
    c.kp = 0.5;
    assert_int_equal(mn_pid_init(&pid, &c), MN_OK);
    mn_pid_config_t bad = c;
    bad.kd = -1;
    assert_int_equal(mn_pid_set_config(&pid, &bad), MN_ERR_RANGE);
    assert_int_equal(mn_pid_set_config(NULL, &c), MN_ERR_NULL);
    assert_memory_equal(&pid.cfg, &c, sizeof c);
    assert_near(step(&pid, 1.0, 0.0, 0.001), 0.5, 1e-12);
}

static void test_proportional_and_clamp(void **state)
{
    (void)state;
    mn_pid_t pid;
    mn_pid_config_t c = base_cfg();
    c.kp = 0.02;
    assert_int_equal(mn_pid_init(&pid, &c), MN_OK);
    /* 0.02 * (30 - 10) = 0.4 */
    assert_near(step(&pid, 30, 10, 0.001), 0.4, 1e-12);
    assert_near(step(&pid, -10, 5, 0.001), -0.3, 1e-12);
    /* 0.02 * 100 = 2 -> clamped to 1 */
    assert_near(step(&pid, 100, 0, 0.001), 1.0, 0);
    assert_true(pid.last_limited);
    assert_near(step(&pid, -100, 0, 0.001), -1.0, 0);
}

static void test_integral_accumulates_and_clamps(void **state)
{
    (void)state;
    mn_pid_t pid;
    mn_pid_config_t c = base_cfg();
    c.ki = 0.5;          /* output per rad/s*s */
    c.integral_max = 0.3;
    c.out_max = 10;
    c.out_min = -10;
    assert_int_equal(mn_pid_init(&pid, &c), MN_OK);
    /* e = 2 rad/s, dt = 0.01 s: increment 0.5*2*0.01 = 0.01 per step. */
    for (int k = 1; k <= 20; ++k) {
        mn_real_t u = step(&pid, 2, 0, 0.01);
        assert_near(u, 0.01 * k, 1e-12);
    }
    /* After 30 steps the bound 0.3 is reached and held. */
    for (int k = 21; k <= 60; ++k) {
        step(&pid, 2, 0, 0.01);
    }
    assert_near(pid.integral, 0.3, 1e-12);
    /* A different dt is picked up: e = -1, dt = 0.1 -> increment -0.05. */
    assert_near(step(&pid, 0, 1, 0.1), 0.25, 1e-12);
    /* Reset clears it. */
    assert_int_equal(mn_pid_reset(&pid, 0), MN_OK);
    assert_near(pid.integral, 0, 0);
    assert_near(step(&pid, 1, 0, 0.01), 0.005, 1e-12);
}

static void test_derivative_on_measurement(void **state)
{
    (void)state;
    mn_pid_t pid;
    mn_pid_config_t c = base_cfg();
    c.kd = 0.001; /* output per (rad/s per s) */
    c.out_max = 100;
    c.out_min = -100;
    assert_int_equal(mn_pid_init(&pid, &c), MN_OK);
    /* First step: no history, no derivative even though the measurement is far from zero. */
    assert_near(step(&pid, 0, 50, 0.01), 0, 0);
    /* Setpoint step with constant measurement: no kick. */
    assert_near(step(&pid, 1000, 50, 0.01), 0, 0);
    /* Measurement rising 2 rad/s per 0.01 s = 200 rad/s^2 -> D = -0.001 * 200 = -0.2 */
    assert_near(step(&pid, 1000, 52, 0.01), -0.2, 1e-12);
    assert_near(step(&pid, 1000, 54, 0.01), -0.2, 1e-12);
    /* Reset: first step after it has no derivative again. */
    assert_int_equal(mn_pid_reset(&pid, 0), MN_OK);
    assert_near(step(&pid, 0, 10, 0.01), 0, 0);
}

static void test_derivative_low_pass(void **state)
{
    (void)state;
    mn_pid_t pid;
    mn_pid_config_t c = base_cfg();
    c.kd = 0.01;
    c.d_filter_tau_s = 0.04;
    c.out_max = 100;
    c.out_min = -100;
    assert_int_equal(mn_pid_init(&pid, &c), MN_OK);
    const double dt = 0.01;
    const double alpha = dt / (0.04 + dt); /* 0.2 */
    step(&pid, 0, 0, dt);
    /* Measurement ramp of 1 rad/s per step: raw D = -0.01 * 100 = -1 each step.
     * The filtered value follows y_k = y_{k-1} + a (x - y_{k-1}) -> -1 * (1 - (1-a)^k). */
    for (int k = 1; k <= 30; ++k) {
        mn_real_t u = step(&pid, 0, -(mn_real_t)0 + k, dt);
        double expect = -1.0 * (1.0 - pow(1.0 - alpha, k));
        assert_near(u, expect, 1e-12);
    }
}

static void test_feedforward_and_friction(void **state)
{
    (void)state;
    mn_pid_t pid;
    mn_pid_config_t c = base_cfg();
    c.kff = 0.01;
    c.kfriction = 0.05;
    c.friction_deadband_radps = 0.5;
    assert_int_equal(mn_pid_init(&pid, &c), MN_OK);
    assert_near(step(&pid, 20, 20, 0.001), 0.01 * 20 + 0.05, 1e-12);
    assert_near(step(&pid, -20, -20, 0.001), -0.01 * 20 - 0.05, 1e-12);
    /* inside the deadband: no friction term */
    assert_near(step(&pid, 0.4, 0, 0.001), 0.004, 1e-12);
    assert_near(step(&pid, 0, 0, 0.001), 0, 0);
}

static void test_slew_limit(void **state)
{
    (void)state;
    mn_pid_t pid;
    mn_pid_config_t c = base_cfg();
    c.kp = 1;
    c.slew_per_s = 2; /* 2 duty per second = 0.002 per 1 ms step */
    assert_int_equal(mn_pid_init(&pid, &c), MN_OK);
    mn_real_t prev = 0;
    int steps_to_target = -1;
    for (int k = 1; k <= 600; ++k) {
        mn_real_t u = step(&pid, 0.8, 0, 0.001);
        assert_true(fabs(u - prev) <= 0.002 + 1e-12);
        if (steps_to_target < 0 && fabs(u - 0.8) < 1e-9) {
            steps_to_target = k;
        }
        prev = u;
    }
    /* 0.8 / 0.002 = 400 steps */
    assert_int_equal(steps_to_target, 400);
    /* and the way down too */
    mn_real_t u = step(&pid, -0.8, 0, 0.001);
    assert_near(u, 0.798, 1e-12);
}

static void test_anti_windup(void **state)
{
    (void)state;
    mn_pid_t pid;
    mn_pid_config_t c = base_cfg();
    c.kp = 0.1;
    c.ki = 1;
    c.integral_max = 5; /* far beyond the output range: only conditional integration helps */
    assert_int_equal(mn_pid_init(&pid, &c), MN_OK);
    /* Large error for 2 s at 1 kHz: P alone (0.1*20 = 2) saturates, integration must stop. */
    for (int k = 0; k < 2000; ++k) {
        assert_near(step(&pid, 20, 0, 0.001), 1, 0);
    }
    assert_true(pid.integral <= 1e-12);
    /* Error reverses: without windup the output leaves +1 at once. 0.1 * (-1) + I(<= 0) < 0 */
    assert_true(step(&pid, 0, 1, 0.001) < 0);

    /* Moderate error, P not saturated: the integral grows until P + I reaches the limit and no
     * further: it stays within one increment (1 * 2 * 0.001) below 1 - P = 0.8. */
    assert_int_equal(mn_pid_reset(&pid, 0), MN_OK);
    for (int k = 0; k < 5000; ++k) {
        step(&pid, 2, 0, 0.001); /* P = 0.2 */
    }
    assert_true(pid.integral <= 0.8 + 1e-12);
    assert_true(pid.integral >= 0.8 - 0.002 - 1e-12);
}

static void test_bad_input_leaves_state(void **state)
{
    (void)state;
    mn_pid_t pid;
    memset(&pid, 0, sizeof pid);
    mn_pid_config_t c = base_cfg();
    c.kp = 0.1;
    c.ki = 0.2;
    c.kd = 0.001;
    c.slew_per_s = 10;
    assert_int_equal(mn_pid_init(&pid, &c), MN_OK);
    step(&pid, 3, 1, 0.001);
    step(&pid, 3, 1.5, 0.001);
    mn_pid_t before = pid;
    mn_real_t u = 42;
    assert_int_equal(mn_pid_step(&pid, NAN, 1, 0.001, &u), MN_ERR_NONFINITE);
    assert_int_equal(mn_pid_step(&pid, 1, INFINITY, 0.001, &u), MN_ERR_NONFINITE);
    assert_int_equal(mn_pid_step(&pid, 1, 1, NAN, &u), MN_ERR_NONFINITE);
    assert_int_equal(mn_pid_step(&pid, 1, 1, -INFINITY, &u), MN_ERR_NONFINITE);
    assert_int_equal(mn_pid_step(&pid, 1, 1, 0, &u), MN_ERR_RANGE);
    assert_int_equal(mn_pid_step(&pid, 1, 1, -0.0, &u), MN_ERR_RANGE);
    assert_int_equal(mn_pid_step(&pid, 1, 1, -0.001, &u), MN_ERR_RANGE);
    assert_int_equal(mn_pid_step(&pid, 1, 1, 1e-320, &u), MN_ERR_RANGE); /* kd/dt overflows */
    assert_int_equal(mn_pid_step(&pid, 1e308, -1e308, 0.001, &u), MN_ERR_RANGE);
    assert_int_equal(mn_pid_step(NULL, 1, 1, 0.001, &u), MN_ERR_NULL);
    assert_int_equal(mn_pid_step(&pid, 1, 1, 0.001, NULL), MN_ERR_NULL);
    assert_int_equal(mn_pid_reset(&pid, NAN), MN_ERR_NONFINITE);
    assert_memory_equal(&pid, &before, sizeof pid);
    assert_near(u, 42, 0);
}

/* Motor + wheel as a first-order plant: T dw/dt = K u - w (K rad/s per unit duty). */
static void test_closed_loop_first_order_motor(void **state)
{
    (void)state;
    const double K = 52.0, T = 0.05, dt = 0.001; /* ~500 rpm at full duty, 50 ms */
    mn_pid_t pid;
    mn_pid_config_t c = base_cfg();
    /* Pole placement for a PI on a first-order plant: closed loop s^2 + (1+K kp)/T s + K ki/T,
     * chosen for wn = 40 rad/s, zeta = 1: kp = (2 zeta wn T - 1)/K, ki = wn^2 T / K. */
    c.kp = (2 * 40 * T - 1) / K;
    c.ki = 40.0 * 40.0 * T / K;
    c.kff = 1 / K;
    c.slew_per_s = 20;
    c.integral_max = 0.5;
    assert_int_equal(mn_pid_init(&pid, &c), MN_OK);
    double w = 0, u_prev = 0, max_du = 0;
    const double sp = 30; /* rad/s */
    for (int k = 0; k < 1000; ++k) {
        mn_real_t u = step(&pid, sp, w, dt);
        max_du = fmax(max_du, fabs(u - u_prev));
        u_prev = u;
        /* exact discretisation of the plant over one step with u held */
        double a = exp(-dt / T);
        w = a * w + (1 - a) * K * u;
    }
    assert_true(fabs(w - sp) < 1e-3 * sp);
    assert_true(max_du <= 20 * dt + 1e-12);
    /* Load disturbance (the plant loses 20 % of its gain): the integral removes the offset. */
    for (int k = 0; k < 2000; ++k) {
        mn_real_t u = step(&pid, sp, w, dt);
        double a = exp(-dt / T);
        w = a * w + (1 - a) * 0.8 * K * u;
    }
    assert_true(fabs(w - sp) < 1e-3 * sp);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_config_validation),
        cmocka_unit_test(test_proportional_and_clamp),
        cmocka_unit_test(test_integral_accumulates_and_clamps),
        cmocka_unit_test(test_derivative_on_measurement),
        cmocka_unit_test(test_derivative_low_pass),
        cmocka_unit_test(test_feedforward_and_friction),
        cmocka_unit_test(test_slew_limit),
        cmocka_unit_test(test_anti_windup),
        cmocka_unit_test(test_bad_input_leaves_state),
        cmocka_unit_test(test_closed_loop_first_order_motor),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
