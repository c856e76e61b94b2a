/* Fixed-point twin of the wheel-speed PID (mecanav/pid_q.h) against the float law (mecanav/pid.h):
 * init and its errors, the 2^-8 rad/s conversion over every int16 against its stated bound, the
 * differential test on random inputs (diff_harness.h) within the header's error bound, and a
 * closed loop on a first-order motor. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <string.h>
#include <math.h>
#include <stdlib.h>
#include <cmocka.h>

#include "mecanav/pid.h"
#include "mecanav/pid_q.h"
#include "diff_harness.h"
#include "est_near.h"
#include "slave_config.h" /* SLV_RADPS_PER_UNIT: the slave's speed unit */

/* Encoder speed counts over an 8 ms window of a 512-line x4 encoder on a 15:1 gearhead:
 * one count = 2 pi / (2048 * 15) rad of wheel per 8 ms. Output: PWM TOP 799 -> 1/799 duty. */
#define SL (2 * 3.14159265358979323846 / (2048.0 * 15.0) / 0.008)
#define OL (1.0 / 799.0)

static mn_pid_config_t q_cfg(void)
{
    /* alpha = dt / (tau + dt) = 0.001 / 0.004 = 1/4 exactly: a power of two */
    const mn_pid_config_t c = {.kp = 0.02, .ki = 0.5, .kd = 0.0002, .kff = 0.019, .kfriction = 0.03,
                               .friction_deadband_radps = 0.2, .d_filter_tau_s = 0.003, .integral_max = 0.4,
                               .out_min = -1, .out_max = 1, .slew_per_s = 40};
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
    assert_near(q.gain_error_max, fabs(10 - gi) / gi, 1e-6);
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
 * slave's unit, this file's SL and the smallest unit the factor allows. Bound (pid_q.h): the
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

/* Open loop on random inputs from a seed (a measurement random walk drawn towards the setpoint, a
 * new setpoint every 500 steps), the limits wide so that none acts (checked at every step): the twin follows the float law within the
 * bound of mecanav/pid_q.h, 1 + 2 gain_error_max (|P| + |I| + |D| + |FF|) LSB. */
typedef struct {
    mn_pidq_t q;
    mn_pid_t pid;
    mn_pidq_scale_t sc;
    int16_t sp, meas;
} open_loop_t;

static void open_loop_step(void *ctx, diff_rng_t *rng, int k, diff_stat_t *st)
{
    open_loop_t *o = ctx;
    o->meas = (int16_t)(o->meas + diff_int(rng, -10, 10) + (o->sp - o->meas) / 64); /* a walk about sp */
    if (k % 500 == 0) {
        o->sp = (int16_t)diff_int(rng, -300, 299);
    }
    const int16_t uq = mn_pidq_step(&o->q, o->sp, o->meas);
    mn_real_t uf;
    assert_int_equal(mn_pid_step(&o->pid, o->sp * SL, o->meas * SL, 0.001, &uf), MN_OK);
    /* the bound's condition: no limit acts (clamp, slew, integral bound) */
    assert_false(o->pid.last_limited);
    assert_true(fabs(o->pid.integral) < o->pid.cfg.integral_max);
    const double terms = (fabs(o->pid.last_p) + fabs(o->pid.integral) + fabs(o->pid.last_d) + fabs(o->pid.last_ff)) /
                         o->sc.output_lsb;
    diff_check(st, k, "output LSB", uq, uf / o->sc.output_lsb, 1.0 + 2 * o->q.gain_error_max * terms);
}

static void test_pidq_matches_float_open_loop(void **state)
{
    (void)state;
    mn_pid_config_t c = q_cfg();
    c.out_min = -8;
    c.out_max = 8; /* wide: no clamp, isolates the arithmetic */
    c.slew_per_s = 0;
    c.integral_max = 8;
    for (uint32_t seed = 1; seed <= 3; ++seed) {
        static open_loop_t o;
        o.sc.speed_lsb_radps = SL;
        o.sc.output_lsb = 1.0 / 1000.0;
        o.sp = 200;
        o.meas = 180;
        assert_int_equal(mn_pidq_init(&o.q, &c, &o.sc, 0.001), MN_OK);
        assert_int_equal(mn_pid_init(&o.pid, &c), MN_OK);
        diff_run("pidq open loop", seed, 3000, open_loop_step, &o);
    }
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
        cmocka_unit_test(test_pidq_init_and_errors),
        cmocka_unit_test(test_pidq_q8_conversion),
        cmocka_unit_test(test_pidq_matches_float_open_loop),
        cmocka_unit_test(test_pidq_closed_loop_motor),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
