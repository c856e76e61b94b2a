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
#include "slave_config.h" /* SLV_RADPS_PER_UNIT: the slave's speed unit */

/* cmocka 1.1.5 has no double assertion: |a - b| <= tol, printing both values on failure. */
#define assert_double_equal(a, b, tol)                                                           \
    do {                                                                                         \
        const double a_ = (double)(a), b_ = (double)(b), t_ = (double)(tol);                     \
        if (!(fabs(a_ - b_) <= t_)) {                                                            \
            fail_msg("%s = %.17g, expected %.17g (tol %g)", #a, a_, b_, t_);                     \
        }                                                                                        \
    } while (0)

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
    assert_double_equal(step(&pid, 1.0, 0.0, 0.001), 0.5, 1e-12);
}

static void test_proportional_and_clamp(void **state)
{
    (void)state;
    mn_pid_t pid;
    mn_pid_config_t c = base_cfg();
    c.kp = 0.02;
    assert_int_equal(mn_pid_init(&pid, &c), MN_OK);
    /* 0.02 * (30 - 10) = 0.4 */
    assert_double_equal(step(&pid, 30, 10, 0.001), 0.4, 1e-12);
    assert_double_equal(step(&pid, -10, 5, 0.001), -0.3, 1e-12);
    /* 0.02 * 100 = 2 -> clamped to 1 */
    assert_double_equal(step(&pid, 100, 0, 0.001), 1.0, 0);
    assert_true(pid.last_limited);
    assert_double_equal(step(&pid, -100, 0, 0.001), -1.0, 0);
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
        assert_double_equal(u, 0.01 * k, 1e-12);
    }
    /* After 30 steps the bound 0.3 is reached and held. */
    for (int k = 21; k <= 60; ++k) {
        step(&pid, 2, 0, 0.01);
    }
    assert_double_equal(pid.integral, 0.3, 1e-12);
    /* A different dt is picked up: e = -1, dt = 0.1 -> increment -0.05. */
    assert_double_equal(step(&pid, 0, 1, 0.1), 0.25, 1e-12);
    /* Reset clears it. */
    assert_int_equal(mn_pid_reset(&pid, 0), MN_OK);
    assert_double_equal(pid.integral, 0, 0);
    assert_double_equal(step(&pid, 1, 0, 0.01), 0.005, 1e-12);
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
    assert_double_equal(step(&pid, 0, 50, 0.01), 0, 0);
    /* Setpoint step with constant measurement: no kick. */
    assert_double_equal(step(&pid, 1000, 50, 0.01), 0, 0);
    /* Measurement rising 2 rad/s per 0.01 s = 200 rad/s^2 -> D = -0.001 * 200 = -0.2 */
    assert_double_equal(step(&pid, 1000, 52, 0.01), -0.2, 1e-12);
    assert_double_equal(step(&pid, 1000, 54, 0.01), -0.2, 1e-12);
    /* Reset: first step after it has no derivative again. */
    assert_int_equal(mn_pid_reset(&pid, 0), MN_OK);
    assert_double_equal(step(&pid, 0, 10, 0.01), 0, 0);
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
        assert_double_equal(u, expect, 1e-12);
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
    assert_double_equal(step(&pid, 20, 20, 0.001), 0.01 * 20 + 0.05, 1e-12);
    assert_double_equal(step(&pid, -20, -20, 0.001), -0.01 * 20 - 0.05, 1e-12);
    /* inside the deadband: no friction term */
    assert_double_equal(step(&pid, 0.4, 0, 0.001), 0.004, 1e-12);
    assert_double_equal(step(&pid, 0, 0, 0.001), 0, 0);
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
    assert_double_equal(u, 0.798, 1e-12);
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
        assert_double_equal(step(&pid, 20, 0, 0.001), 1, 0);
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
    assert_double_equal(u, 42, 0);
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

/* ---- fixed-point variant against the float law ------------------------------------------- */

/* Encoder speed counts over an 8 ms window of a 512-line x4 encoder on a 15:1 gearhead:
 * one count = 2 pi / (2048 * 15) rad of wheel per 8 ms. Output: PWM TOP 799 -> 1/799 duty. */
#define SL (2 * 3.14159265358979323846 / (2048.0 * 15.0) / 0.008)
#define OL (1.0 / 799.0)

static mn_pid_config_t q_cfg(void)
{
    mn_pid_config_t c = base_cfg();
    c.kp = 0.02;
    c.ki = 0.5;
    c.kd = 0.0002;
    c.d_filter_tau_s = 0.003; /* alpha = 0.001 / 0.004 = 1/4 exactly: a power of two */
    c.kff = 0.019;
    c.kfriction = 0.03;
    c.friction_deadband_radps = 0.2;
    c.integral_max = 0.4;
    c.slew_per_s = 40;
    return c;
}

static void test_pidq_init_and_errors(void **state)
{
    (void)state;
    mn_pidq_t q;
    memset(&q, 0x5A, sizeof q);
    mn_pidq_t before = q;
    mn_pid_config_t c = q_cfg();
    mn_pidq_scale_t sc = {SL, OL};
    assert_int_equal(mn_pidq_init(NULL, &c, &sc, 0.001), MN_ERR_NULL);
    assert_int_equal(mn_pidq_init(&q, &c, NULL, 0.001), MN_ERR_NULL);
    assert_int_equal(mn_pidq_init(&q, &c, &sc, 0), MN_ERR_RANGE);
    assert_int_equal(mn_pidq_init(&q, &c, &sc, NAN), MN_ERR_NONFINITE);
    mn_pidq_scale_t bad = {0, OL};
    assert_int_equal(mn_pidq_init(&q, &c, &bad, 0.001), MN_ERR_RANGE);
    bad.speed_lsb_radps = SL;
    bad.output_lsb = 1e-4; /* +-1 duty = +-10000 LSB > 8191 */
    assert_int_equal(mn_pidq_init(&q, &c, &bad, 0.001), MN_ERR_RANGE);
    mn_pid_config_t tiny = c;
    tiny.ki = 1e-7; /* ki dt in LSB/LSB far below 2^-16 * 8 */
    assert_int_equal(mn_pidq_init(&q, &tiny, &sc, 0.001), MN_ERR_RANGE);
    mn_pid_config_t neg = c;
    neg.kp = -1;
    assert_int_equal(mn_pidq_init(&q, &neg, &sc, 0.001), MN_ERR_RANGE);
    assert_memory_equal(&q, &before, sizeof q);

    assert_int_equal(mn_pidq_init(&q, &c, &sc, 0.001), MN_OK);
    /* kd/dt = 0.2 duty per rad/s -> 0.2 * SL * 799 = 4.085 LSB/LSB, the largest gain:
     * gains are kept <= 8191: 4.085 * 2^11 = 8366 > 8191, 4.085 * 2^10 = 4183 -> shift 10 */
    assert_int_equal(q.shift, 10);
    assert_int_equal(q.d_shift, 2);
    /* the smallest gain, ki dt = 0.5 * 0.001 * SL * 799 * 2^10 = 10.46 -> 10: the largest error */
    const double gi = 0.5 * 0.001 * SL / OL * 1024;
    assert_int_equal(q.ki_q, 10);
    assert_double_equal(q.gain_error_max, fabs(10 - gi) / gi, 1e-6);
    int16_t l = 0;
    assert_int_equal(mn_pidq_speed_lsb(&sc, 10 * SL + 0.4 * SL, &l), MN_OK);
    assert_int_equal(l, 10);
    assert_int_equal(mn_pidq_speed_lsb(&sc, -10.6 * SL, &l), MN_OK);
    assert_int_equal(l, -11);
    assert_int_equal(mn_pidq_speed_lsb(&sc, 1e9, &l), MN_OK);
    assert_int_equal(l, 32767);
    assert_int_equal(mn_pidq_speed_lsb(&sc, NAN, &l), MN_ERR_NONFINITE);
}

/* 2^-8 rad/s -> speed LSB in integers (mn_pidq_q8_to_lsb) over the whole int16 range, for the
 * slave's unit, this file's SL and the smallest unit the factor allows. Bound (pid.h): the
 * factor is round(256 / speed_lsb), off by <= 1/2 in Q16 (double on the host), so the result is
 * within 1/2 (rounding) + 2^15 * (1/2) / 2^16 = 3/4 LSB of the exact w / 256 / speed_lsb, and
 * therefore within 1 LSB of the float mn_pidq_speed_lsb (the exact value rounded). */
static void test_pidq_q8_conversion(void **state)
{
    (void)state;
    const double units[] = {SLV_RADPS_PER_UNIT, SL, 256.0 / 65534.0, 0.7};
    for (size_t u = 0; u < sizeof units / sizeof units[0]; ++u) {
        const mn_pidq_scale_t sc = {units[u], OL};
        uint16_t k = 0;
        assert_int_equal(mn_pidq_q8_factor(&sc, &k), MN_OK);
        assert_int_equal(k, (uint16_t)lround(256.0 / units[u])); /* independent rounding */
        double worst_exact = 0;
        long differ = 0;
        for (int32_t w = -32768; w <= 32767; ++w) {
            const int16_t got = mn_pidq_q8_to_lsb(k, (int16_t)w);
            double exact = (double)w / 256.0 / units[u];
            exact = exact > 32767 ? 32767 : (exact < -32767 ? -32767 : exact);
            const double e = fabs((double)got - exact);
            worst_exact = e > worst_exact ? e : worst_exact;
            int16_t ref = 0;
            assert_int_equal(mn_pidq_speed_lsb(&sc, (double)w / 256.0, &ref), MN_OK);
            assert_true(abs((int)got - (int)ref) <= 1);
            differ += got != ref;
        }
        assert_true(worst_exact <= 0.75 + 1e-9);
        print_message("unit %.6g rad/s: k_q16 %u, worst |lsb - exact| %.4f, %ld of 65536 differ from float by 1\n",
                      units[u], k, worst_exact, differ);
    }
    /* the slave's factor: 256 / (2 pi / (1024 * 15) / 0.004 / 8) = 20026.6... */
    const mn_pidq_scale_t slave = {SLV_RADPS_PER_UNIT, OL};
    uint16_t k = 0;
    assert_int_equal(mn_pidq_q8_factor(&slave, &k), MN_OK);
    assert_int_equal(k, (uint16_t)lround(256.0 * 1024 * 15 * 0.004 * 8 / (2 * 3.14159265358979323846)));
    /* errors leave *k alone */
    k = 77;
    mn_pidq_scale_t bad = {0, OL};
    assert_int_equal(mn_pidq_q8_factor(&bad, &k), MN_ERR_RANGE);
    bad.speed_lsb_radps = -1;
    assert_int_equal(mn_pidq_q8_factor(&bad, &k), MN_ERR_RANGE);
    bad.speed_lsb_radps = 256.0 / 65535.0; /* factor 65535: the product could overflow */
    assert_int_equal(mn_pidq_q8_factor(&bad, &k), MN_ERR_RANGE);
    bad.speed_lsb_radps = 1e-310; /* 256 / it is infinite */
    assert_int_equal(mn_pidq_q8_factor(&bad, &k), MN_ERR_RANGE);
    bad.speed_lsb_radps = NAN;
    assert_int_equal(mn_pidq_q8_factor(&bad, &k), MN_ERR_NONFINITE);
    assert_int_equal(mn_pidq_q8_factor(NULL, &k), MN_ERR_NULL);
    assert_int_equal(mn_pidq_q8_factor(&slave, NULL), MN_ERR_NULL);
    assert_int_equal(k, 77);
}

/* Open loop, random inputs inside the limits: the fixed-point output follows the float one to
 * within rounding (half an LSB) plus the gains' rounding error on the terms. */
static void test_pidq_matches_float_open_loop(void **state)
{
    (void)state;
    mn_pid_config_t c = q_cfg();
    c.out_min = -8;
    c.out_max = 8; /* wide: no clamp, isolates the arithmetic */
    c.slew_per_s = 0;
    c.integral_max = 8;
    const mn_pidq_scale_t sc = {SL, 1.0 / 1000.0};
    mn_pidq_t q;
    mn_pid_t pid;
    assert_int_equal(mn_pidq_init(&q, &c, &sc, 0.001), MN_OK);
    assert_int_equal(mn_pid_init(&pid, &c), MN_OK);
    unsigned seed = 12345;
    int16_t sp = 200, meas = 180;
    double worst = 0;
    for (int k = 0; k < 3000; ++k) {
        seed = seed * 1103515245u + 12345u;
        meas = (int16_t)(meas + (int)((seed >> 16) % 21) - 10);
        if (k % 500 == 0) {
            sp = (int16_t)(-300 + (int)((seed >> 8) % 600));
        }
        int16_t uq = mn_pidq_step(&q, sp, meas);
        mn_real_t uf;
        assert_int_equal(mn_pid_step(&pid, sp * SL, meas * SL, 0.001, &uf), MN_OK);
        double uf_lsb = uf / sc.output_lsb;
        double terms = (fabs(pid.last_p) + fabs(pid.integral) + fabs(pid.last_d) + fabs(pid.last_ff)) / sc.output_lsb;
        double tol = 1.0 + 2 * q.gain_error_max * terms;
        worst = fmax(worst, fabs(uq - uf_lsb));
        if (!(fabs(uq - uf_lsb) <= tol)) {
            fail_msg("step %d: fixed %d LSB, float %.3f LSB, tol %.3f", k, uq, uf_lsb, tol);
        }
    }
    assert_true(worst > 0); /* the comparison saw rounding, it is not comparing a copy */
}

/* Closed loop on the first-order motor at 1 kHz with clamp and slew: both reach the setpoint
 * and their speed traces stay close. */
static void test_pidq_closed_loop_motor(void **state)
{
    (void)state;
    const double K = 52.0, T = 0.05, dt = 0.001, a = exp(-dt / T);
    mn_pid_config_t c = q_cfg();
    const mn_pidq_scale_t sc = {SL, OL};
    mn_pidq_t q;
    mn_pid_t pid;
    assert_int_equal(mn_pidq_init(&q, &c, &sc, dt), MN_OK);
    assert_int_equal(mn_pid_init(&pid, &c), MN_OK);
    double wq = 0, wf = 0, max_diff = 0;
    int16_t sp_lsb;
    assert_int_equal(mn_pidq_speed_lsb(&sc, 30.0, &sp_lsb), MN_OK);
    int16_t prev_out = 0;
    for (int k = 0; k < 1500; ++k) {
        /* measurement quantised to speed counts, as the firmware would see it */
        int16_t m_lsb = (int16_t)lround(wq / SL);
        int16_t uq = mn_pidq_step(&q, sp_lsb, m_lsb);
        assert_true(abs(uq - prev_out) <= (int)ceil(40 * dt / OL) + 1); /* slew: 40 duty/s */
        assert_true(uq <= 799 && uq >= -799);
        prev_out = uq;
        mn_real_t uf;
        assert_int_equal(mn_pid_step(&pid, sp_lsb * SL, lround(wf / SL) * SL, dt, &uf), MN_OK);
        wq = a * wq + (1 - a) * K * (uq * OL);
        wf = a * wf + (1 - a) * K * uf;
        max_diff = fmax(max_diff, fabs(wq - wf));
    }
    assert_true(fabs(wq - sp_lsb * SL) < 2 * SL); /* within two speed counts */
    assert_true(fabs(wf - sp_lsb * SL) < 2 * SL);
    assert_true(max_diff < 0.5);                   /* rad/s, over the whole transient */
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
        cmocka_unit_test(test_pidq_init_and_errors),
        cmocka_unit_test(test_pidq_q8_conversion),
        cmocka_unit_test(test_pidq_matches_float_open_loop),
        cmocka_unit_test(test_pidq_closed_loop_motor),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
