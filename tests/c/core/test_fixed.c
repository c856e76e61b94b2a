/* Fixed-point formats (mecanav/fixed.h): sincos against libm's sin/cos at every 2^14-th binary
 * angle and at random angles, conversions (to real, duty to Q15) against their definitions. */
#include <setjmp.h>
#include <stdlib.h>
#include <stdarg.h>
#include <stddef.h>
#include <string.h>
#include <math.h>
#include <stdint.h>
#include <cmocka.h>

#include "mecanav/fixed.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

static double rad_of(uint32_t bam)
{
    return (double)bam * (2.0 * M_PI / 4294967296.0);
}

static void check_angle(uint32_t bam, int *worst_err, int *worst_norm)
{
    int16_t c, s;
    mn_q_sincos(bam, &c, &s);
    const double th = rad_of(bam);
    const int ec = abs((int)c - (int)lrint(cos(th) * 16384.0));
    const int es = abs((int)s - (int)lrint(sin(th) * 16384.0));
    const int en = abs((int)lrint(((double)c * c + (double)s * s) / 16384.0) - 16384);
    if (ec > *worst_err) {
        *worst_err = ec;
    }
    if (es > *worst_err) {
        *worst_err = es;
    }
    if (en > *worst_norm) {
        *worst_norm = en;
    }
}

static void test_sincos_accuracy(void **state)
{
    (void)state;
    int worst = 0, worst_norm = 0;
    for (uint32_t k = 0; k < (1u << 18); k++) {
        check_angle(k << 14, &worst, &worst_norm);
    }
    uint32_t x = 12345u; /* xorshift: angles off the grid */
    for (int k = 0; k < 200000; k++) {
        x ^= x << 13;
        x ^= x >> 17;
        x ^= x << 5;
        check_angle(x, &worst, &worst_norm);
    }
    assert_true(worst <= 1);
    assert_true(worst_norm <= 2);
    /* the exact values at the quarter turns */
    const uint32_t q[4] = {0u, 1u << 30, 2u << 30, 3u << 30};
    const int16_t ec[4] = {16384, 0, -16384, 0}, es[4] = {0, 16384, 0, -16384};
    for (int i = 0; i < 4; i++) {
        int16_t c, s;
        mn_q_sincos(q[i], &c, &s);
        assert_int_equal(c, ec[i]);
        assert_int_equal(s, es[i]);
    }
}

static void test_to_real(void **state)
{
    (void)state;
    const int32_t v[] = {0, 1, -1, 65536, -65536, 123456789, -2147483647 - 1, 2147483647, 3, -7};
    for (size_t i = 0; i < sizeof v / sizeof v[0]; i++) {
        for (uint8_t f = 0; f <= 40; f += 4) {
            const double want = ldexp((double)v[i], -(int)f);
            assert_true(mn_q_to_real(v[i], f) == (mn_real_t)want);
        }
    }
}

/* mn_q_duty_q15 against its definition: trunc(duty 2^15) saturated to +-32767, NaN -> 0. */
static int16_t duty_ref(double u)
{
    if (isnan(u)) {
        return 0;
    }
    const double t = trunc(u * 32768.0);
    return (int16_t)(t > 32767.0 ? 32767 : (t < -32767.0 ? -32767 : t));
}

static void test_duty_q15(void **state)
{
    (void)state;
    const double special[] = {0.0, -0.0, 1.0, -1.0, 0.99999, -0.99999, 1.0 / 32768.0, -1.0 / 32768.0,
                              0.99 / 32768.0, 1e-40, -1e-40, 2.0, -3.5, 1e30, -1e30, INFINITY, -INFINITY,
                              NAN, 0.5, -0.25, 32767.0 / 32768.0, 32767.5 / 32768.0};
    for (size_t i = 0; i < sizeof special / sizeof special[0]; i++) {
        const mn_real_t u = (mn_real_t)special[i];
        assert_int_equal(mn_q_duty_q15(u), duty_ref((double)u));
    }
    srand(7);
    for (int k = 0; k < 200000; k++) {
        const mn_real_t u = (mn_real_t)(3.0 * rand() / (double)RAND_MAX - 1.5);
        assert_int_equal(mn_q_duty_q15(u), duty_ref((double)u));
    }
}

static void test_pose_round_trip(void **state)
{
    (void)state;
    const mn_pose2d_t p[] = {{1.25, -3.5, 0.3}, {-100.0, 7.0, -3.0}, {0, 0, 3.14159}, {32766.0, -32766.0, 10.0}};
    for (size_t i = 0; i < sizeof p / sizeof p[0]; i++) {
        mn_qpose_t q;
        assert_int_equal(mn_qpose_from_pose(&p[i], &q), MN_OK);
        assert_int_equal(q.x_q16m, (int32_t)lrint(p[i].x_m * 65536.0));
        assert_int_equal(q.y_q16m, (int32_t)lrint(p[i].y_m * 65536.0));
        mn_pose2d_t b;
        assert_int_equal(mn_qpose_to_pose(&q, &b), MN_OK);
        assert_true(fabs(b.x_m - p[i].x_m) <= 0.5 / 65536.0);
        assert_true(fabs(b.y_m - p[i].y_m) <= 0.5 / 65536.0);
        const double dth = remainder(b.theta_rad - p[i].theta_rad, 2.0 * M_PI);
        assert_true(fabs(dth) < 1e-8);
        assert_true(b.theta_rad >= -M_PI && b.theta_rad < M_PI);
        assert_true(abs(q.cos_q14 - (int)lrint(cos(p[i].theta_rad) * 16384.0)) <= 1);
        assert_true(abs(q.sin_q14 - (int)lrint(sin(p[i].theta_rad) * 16384.0)) <= 1);
    }
    mn_qpose_t q = {1, 2, 3, 4, 5};
    const mn_pose2d_t far = {32768.0, 0, 0}, nan_p = {NAN, 0, 0};
    assert_int_equal(mn_qpose_from_pose(&far, &q), MN_ERR_RANGE);
    assert_int_equal(mn_qpose_from_pose(&nan_p, &q), MN_ERR_NONFINITE);
    assert_int_equal(q.x_q16m, 1); /* untouched on error */
    assert_int_equal(mn_qpose_from_pose(NULL, &q), MN_ERR_NULL);
    /* binary angle <-> rad */
    assert_true(mn_q_bam_from_rad(-M_PI / 2) == (3u << 30));
    assert_true(mn_q_bam_from_rad(5 * M_PI / 2) == (1u << 30));
    assert_true(mn_q_rad_from_bam(2u << 30) == (mn_real_t)-M_PI);
    assert_true(mn_q_bam_from_rad(NAN) == 0u);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_sincos_accuracy),
        cmocka_unit_test(test_to_real),
        cmocka_unit_test(test_duty_q15),
        cmocka_unit_test(test_pose_round_trip),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
