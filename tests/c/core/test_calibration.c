/* Calibration of R: a known R is recovered from a synthetic no-slip spin; the residual equals the
 * batch least-squares residual computed here independently (sum(gy)/sum(g^2), direct SSE). */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <string.h>
#include <math.h>
#include <stdint.h>
#include <cmocka.h>

#include "mecanav/calibration.h"
#include "est_near.h"

#define RAD 0.0762

/* Synthetic spin: the real robot has lx+ly = l_true; the kinematics assume l_nom. The wheels of a
 * pure rotation w turn at (lx+ly) w / r (docs/derivations/kinematics.md), so with the nominal
 * kinematics the wheels report l_true / l_nom times the true rate. */
static void test_recover_known_r(void **state)
{
    (void)state;
    const double lx_nom = 0.22, ly_nom = 0.25, l_true = 0.4935; /* 5 % larger effective lever */
    mn_kinematics_t kin;
    assert_int_equal(mn_kin_init_mecanum(&kin, lx_nom, ly_nom, RAD), MN_OK);
    mn_calib_r_t cal;
    const double r0 = (lx_nom + ly_nom) / sqrt(2.0);
    assert_int_equal(mn_calib_r_init(&cal, r0), MN_OK);
    mn_calib_r_result_t res;
    assert_int_equal(mn_calib_r_result(&cal, &res), MN_ERR_STATE);
    for (int k = 0; k < 500; k++) {
        double om = 2.0 * sin(0.01 * k) + 0.3; /* a spin profile with speed changes */
        double a = l_true * om / RAD;
        mn_wheel_speeds_t w = {{-a, a, -a, a}};
        assert_int_equal(mn_calib_r_add_wheels(&cal, &kin, &w, om), MN_OK);
    }
    assert_int_equal(mn_calib_r_result(&cal, &res), MN_OK);
    assert_int_equal(res.count, 500);
    assert_near(res.scale, l_true / (lx_nom + ly_nom), 1e-12);
    assert_near(res.r_m, l_true / sqrt(2.0), 1e-12); /* the paper's R = (lx+ly)/sqrt2 */
    assert_near(res.rms_residual_radps, 0, 1e-9);
}

/* Noisy samples: the running fit equals the batch fit computed directly. */
static void test_residual_matches_batch(void **state)
{
    (void)state;
    mn_calib_r_t cal;
    assert_int_equal(mn_calib_r_init(&cal, 0.3323), MN_OK);
    double sgy = 0, sgg = 0;
    double g[300], y[300];
    uint32_t lcg = 12345;
    for (int i = 0; i < 300; i++) {
        lcg = lcg * 1664525u + 1013904223u;
        double noise = ((double)(lcg >> 8) / (double)(1u << 24) - 0.5) * 0.02;
        g[i] = 3.0 * cos(0.05 * i);
        y[i] = 0.97 * g[i] + noise;
        sgy += g[i] * y[i];
        sgg += g[i] * g[i];
        assert_int_equal(mn_calib_r_add(&cal, y[i], g[i]), MN_OK);
    }
    double k = sgy / sgg, sse = 0;
    for (int i = 0; i < 300; i++) {
        sse += (y[i] - k * g[i]) * (y[i] - k * g[i]);
    }
    mn_calib_r_result_t res;
    assert_int_equal(mn_calib_r_result(&cal, &res), MN_OK);
    assert_near(res.scale, k, 1e-12);
    assert_near(res.r_m, k * 0.3323, 1e-12);
    assert_near(res.rms_residual_radps, sqrt(sse / 300), 1e-12);
    assert_near(res.rms_residual_mps, 0.3323 * sqrt(sse / 300), 1e-12);
    /* uniform noise of width 0.02 has std 0.02/sqrt(12) = 0.00577: the residual is of that size */
    assert_true(res.rms_residual_radps > 0.004 && res.rms_residual_radps < 0.0075);
}

static void test_bad_input(void **state)
{
    (void)state;
    mn_calib_r_t cal;
    memset(&cal, 0x11, sizeof cal);
    mn_calib_r_t keep = cal;
    assert_int_equal(mn_calib_r_init(&cal, 0), MN_ERR_RANGE);
    assert_int_equal(mn_calib_r_init(&cal, -1), MN_ERR_RANGE);
    assert_int_equal(mn_calib_r_init(&cal, NAN), MN_ERR_NONFINITE);
    assert_int_equal(mn_calib_r_init(NULL, 1), MN_ERR_NULL);
    assert_memory_equal(&cal, &keep, sizeof cal);
    assert_int_equal(mn_calib_r_init(&cal, 0.33), MN_OK);
    assert_int_equal(mn_calib_r_add(&cal, 1.0, 1.0), MN_OK);
    keep = cal;
    assert_int_equal(mn_calib_r_add(&cal, NAN, 1.0), MN_ERR_NONFINITE);
    assert_int_equal(mn_calib_r_add(&cal, 1.0, INFINITY), MN_ERR_NONFINITE);
    assert_int_equal(mn_calib_r_add(NULL, 1.0, 1.0), MN_ERR_NULL);
    mn_kinematics_t kin;
    assert_int_equal(mn_kin_init_mecanum(&kin, 0.22, 0.25, RAD), MN_OK);
    mn_wheel_speeds_t w = {{1, NAN, 0, 0}};
    assert_int_equal(mn_calib_r_add_wheels(&cal, &kin, &w, 1.0), MN_ERR_NONFINITE);
    assert_int_equal(mn_calib_r_add_wheels(&cal, NULL, &w, 1.0), MN_ERR_NULL);
    assert_memory_equal(&cal, &keep, sizeof cal);
    /* only zero gyro samples: no fit */
    assert_int_equal(mn_calib_r_init(&cal, 0.33), MN_OK);
    assert_int_equal(mn_calib_r_add(&cal, 0.1, 0.0), MN_OK);
    mn_calib_r_result_t res;
    assert_int_equal(mn_calib_r_result(&cal, &res), MN_ERR_STATE);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_recover_known_r),
        cmocka_unit_test(test_residual_matches_batch),
        cmocka_unit_test(test_bad_input),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
