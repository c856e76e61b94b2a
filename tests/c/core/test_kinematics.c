/* Kinematics: inverse against the X layout's wheel equations, forward o inverse = identity,
 * triplets exact on consistent speeds, residual zero on consistent speeds (and equal to the
 * hand-derived (w_fl + w_fr - w_rl - w_rr)/2 otherwise), desaturation keeps ratios, bad input. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <string.h>
#include <math.h>
#include <stdint.h>
#include <cmocka.h>

#include "mecanav/kinematics.h"
#include "est_near.h"

#define LX 0.22
#define LY 0.25
#define RAD 0.0762

static const double chassis_cases[][3] = {
    {1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {0.5, -1.2, 0.8}, {-2.0, 0.3, -3.1}, {0, 0, 0}, {1e-3, 4.0, 0.2},
};
#define NCASES (sizeof chassis_cases / sizeof chassis_cases[0])

/* The X-layout wheel equations (docs/derivations/kinematics.md), written out by hand. */
static void design_wheels(double vx, double vy, double om, double lx, double ly, double r, double w[4])
{
    w[0] = (vx - vy - (lx + ly) * om) / r;
    w[1] = (vx + vy + (lx + ly) * om) / r;
    w[2] = (vx + vy - (lx + ly) * om) / r;
    w[3] = (vx - vy + (lx + ly) * om) / r;
}

static void test_inverse_matches_design(void **state)
{
    (void)state;
    mn_kinematics_t kin;
    assert_int_equal(mn_kin_init_mecanum(&kin, LX, LY, RAD), MN_OK);
    for (size_t c = 0; c < NCASES; c++) {
        mn_chassis_speeds_t ch = {chassis_cases[c][0], chassis_cases[c][1], chassis_cases[c][2]};
        mn_wheel_speeds_t w;
        assert_int_equal(mn_kin_inverse(&kin, &ch, &w), MN_OK);
        double e[4];
        design_wheels(ch.vx_mps, ch.vy_mps, ch.omega_radps, LX, LY, RAD, e);
        for (int i = 0; i < 4; i++) {
            assert_near(w.w_radps[i], e[i], 1e-12);
        }
    }
}

/* A general layout (not the mecanum constructor): a rotated, offset, mixed-radius robot. */
static void general_layout(mn_wheel_geom_t g[4])
{
    const mn_wheel_geom_t w[4] = {
        {0.30, 0.21, 0.1, -0.7, 0.05},
        {0.28, -0.26, -0.05, 0.8, 0.06},
        {-0.25, 0.24, 0.0, 0.6, 0.05},
        {-0.31, -0.2, 0.2, -0.75, 0.055},
    };
    memcpy(g, w, sizeof w);
}

static void test_forward_inverse_identity(void **state)
{
    (void)state;
    mn_kinematics_t kins[2];
    mn_wheel_geom_t g[4];
    general_layout(g);
    assert_int_equal(mn_kin_init_mecanum(&kins[0], LX, LY, RAD), MN_OK);
    assert_int_equal(mn_kin_init(&kins[1], g), MN_OK);
    for (int k = 0; k < 2; k++) {
        for (size_t c = 0; c < NCASES; c++) {
            mn_chassis_speeds_t ch = {chassis_cases[c][0], chassis_cases[c][1], chassis_cases[c][2]}, back;
            mn_wheel_speeds_t w;
            assert_int_equal(mn_kin_inverse(&kins[k], &ch, &w), MN_OK);
            assert_int_equal(mn_kin_forward(&kins[k], &w, &back), MN_OK);
            assert_near(back.vx_mps, ch.vx_mps, 1e-12);
            assert_near(back.vy_mps, ch.vy_mps, 1e-12);
            assert_near(back.omega_radps, ch.omega_radps, 1e-12);
            /* Every triplet is exact on consistent speeds; the residual is zero. */
            for (uint8_t ex = 0; ex < 4; ex++) {
                assert_true(kins[k].triplet_mask & (1u << ex));
                mn_chassis_speeds_t t;
                assert_int_equal(mn_kin_forward_triplet(&kins[k], &w, ex, &t), MN_OK);
                assert_near(t.vx_mps, ch.vx_mps, 1e-11);
                assert_near(t.vy_mps, ch.vy_mps, 1e-11);
                assert_near(t.omega_radps, ch.omega_radps, 1e-11);
                /* the triplet does not use the excluded wheel */
                mn_wheel_speeds_t w2 = w;
                w2.w_radps[ex] += 123.0;
                mn_chassis_speeds_t t2;
                assert_int_equal(mn_kin_forward_triplet(&kins[k], &w2, ex, &t2), MN_OK);
                assert_memory_equal(&t, &t2, sizeof t);
            }
            mn_real_t res;
            assert_int_equal(mn_kin_residual(&kins[k], &w, &res), MN_OK);
            assert_near(res, 0, 1e-12);
        }
    }
}

static void test_residual_hand_formula(void **state)
{
    (void)state;
    mn_kinematics_t kin;
    assert_int_equal(mn_kin_init_mecanum(&kin, LX, LY, RAD), MN_OK);
    const mn_wheel_speeds_t w = {{3.0, -1.0, 2.5, 7.0}};
    mn_real_t res;
    assert_int_equal(mn_kin_residual(&kin, &w, &res), MN_OK);
    assert_near(res, (3.0 - 1.0 - 2.5 - 7.0) / 2, 1e-12);
    /* Pair sums: w_rr - w_fl = w_fr - w_rl = 2 (lx+ly) omega / r on consistent data (erratum). */
    mn_chassis_speeds_t ch = {0.4, -0.9, 1.7};
    mn_wheel_speeds_t c;
    assert_int_equal(mn_kin_inverse(&kin, &ch, &c), MN_OK);
    assert_near(c.w_radps[3] - c.w_radps[0], 2 * (LX + LY) * 1.7 / RAD, 1e-12);
    assert_near(c.w_radps[1] - c.w_radps[2], 2 * (LX + LY) * 1.7 / RAD, 1e-12);
}

/* Triplet inverses of the X layout solved by hand (docs/derivations/kinematics.md, section 2). */
static void test_triplet_closed_forms(void **state)
{
    (void)state;
    mn_kinematics_t kin;
    assert_int_equal(mn_kin_init_mecanum(&kin, LX, LY, RAD), MN_OK);
    const double h = RAD / 2, g = RAD / (2 * (LX + LY));
    /* rows vx, vy, omega; columns FL, FR, RL, RR */
    const double t[4][3][4] = {
        {{0, 0, h, h}, {0, h, 0, -h}, {0, g, -g, 0}},  /* without FL */
        {{0, 0, h, h}, {-h, 0, h, 0}, {-g, 0, 0, g}},  /* without FR */
        {{h, h, 0, 0}, {0, h, 0, -h}, {-g, 0, 0, g}},  /* without RL */
        {{h, h, 0, 0}, {-h, 0, h, 0}, {0, g, -g, 0}},  /* without RR */
    };
    for (int k = 0; k < 4; k++) {
        for (int r = 0; r < 3; r++) {
            for (int i = 0; i < 4; i++) {
                assert_near(kin.triplet[k][r][i], t[k][r][i], 1e-12);
            }
        }
    }
    /* least squares and null vector */
    const double q = RAD / 4, u = RAD / (4 * (LX + LY));
    const double f[3][4] = {{q, q, q, q}, {-q, q, q, -q}, {-u, u, -u, u}};
    for (int r = 0; r < 3; r++) {
        for (int i = 0; i < 4; i++) {
            assert_near(kin.fwd[r][i], f[r][i], 1e-12);
        }
    }
    const double n[4] = {0.5, 0.5, -0.5, -0.5};
    for (int i = 0; i < 4; i++) {
        assert_near(kin.null_vec[i], n[i], 1e-12);
    }
}

static void test_desaturate_keeps_ratios(void **state)
{
    (void)state;
    const mn_wheel_speeds_t in = {{10.0, -40.0, 25.0, -5.0}};
    mn_wheel_speeds_t out;
    assert_int_equal(mn_kin_desaturate(&in, 20.0, &out), MN_OK);
    const double k = 20.0 / 40.0;
    for (int i = 0; i < 4; i++) {
        assert_near(out.w_radps[i], in.w_radps[i] * k, 1e-12);
    }
    /* below the limit: unchanged */
    assert_int_equal(mn_kin_desaturate(&in, 50.0, &out), MN_OK);
    assert_memory_equal(&in, &out, sizeof in);
    /* aliasing allowed */
    mn_wheel_speeds_t a = in;
    assert_int_equal(mn_kin_desaturate(&a, 8.0, &a), MN_OK);
    assert_near(a.w_radps[1], -8.0, 1e-12);
    assert_near(a.w_radps[0], 2.0, 1e-12);
    /* bad input */
    mn_wheel_speeds_t keep = out;
    assert_int_equal(mn_kin_desaturate(&in, 0, &out), MN_ERR_RANGE);
    assert_int_equal(mn_kin_desaturate(&in, -1, &out), MN_ERR_RANGE);
    assert_int_equal(mn_kin_desaturate(&in, NAN, &out), MN_ERR_NONFINITE);
    assert_int_equal(mn_kin_desaturate(NULL, 1, &out), MN_ERR_NULL);
    mn_wheel_speeds_t bad = in;
    bad.w_radps[2] = INFINITY;
    assert_int_equal(mn_kin_desaturate(&bad, 1, &out), MN_ERR_NONFINITE);
    assert_memory_equal(&keep, &out, sizeof out);
}

/* The shared-column path of mn_kin_inverse (mecanum X pattern: every column of inv is +-m) gives
 * the general sum inv . v bit for bit; a layout with unequal wheels takes the general path and
 * still matches inv . v. */
static void test_inverse_shared_columns(void **state)
{
    (void)state;
    mn_kinematics_t k;
    assert_int_equal(mn_kin_init_mecanum(&k, 0.22, 0.25, 0.0762), MN_OK);
    assert_int_equal(k.inv_shared, 7);
    mn_wheel_geom_t g[4];
    for (int i = 0; i < 4; i++) {
        g[i] = k.wheel[i];
    }
    g[2].radius_m = 0.08; /* one bigger wheel: its row differs */
    g[3].x_m = -0.2;
    mn_kinematics_t u;
    assert_int_equal(mn_kin_init(&u, g), MN_OK);
    assert_true(u.inv_shared != 7);
    uint32_t seed = 12345u;
    for (int n = 0; n < 200; n++) {
        double v[3];
        for (int c = 0; c < 3; c++) {
            seed = seed * 1664525u + 1013904223u;
            v[c] = ((double)(seed >> 8) / (double)(1u << 24) - 0.5) * 6.0;
        }
        const mn_chassis_speeds_t cs = {v[0], v[1], v[2]};
        const mn_kinematics_t *ks[2] = {&k, &u};
        for (int j = 0; j < 2; j++) {
            mn_wheel_speeds_t w;
            assert_int_equal(mn_kin_inverse(ks[j], &cs, &w), MN_OK);
            for (int i = 0; i < 4; i++) {
                const double want = ks[j]->inv[i][0] * v[0] + ks[j]->inv[i][1] * v[1] + ks[j]->inv[i][2] * v[2];
                assert_true(w.w_radps[i] == want);
            }
        }
    }
}

static void test_bad_input(void **state)
{
    (void)state;
    mn_kinematics_t kin, keep;
    memset(&kin, 0x3C, sizeof kin);
    keep = kin;
    assert_int_equal(mn_kin_init_mecanum(NULL, LX, LY, RAD), MN_ERR_NULL);
    assert_int_equal(mn_kin_init_mecanum(&kin, LX, LY, 0), MN_ERR_RANGE);
    assert_int_equal(mn_kin_init_mecanum(&kin, LX, LY, -0.1), MN_ERR_RANGE);
    assert_int_equal(mn_kin_init_mecanum(&kin, NAN, LY, RAD), MN_ERR_NONFINITE);
    assert_int_equal(mn_kin_init_mecanum(&kin, LX, INFINITY, RAD), MN_ERR_NONFINITE);
    mn_wheel_geom_t g[4];
    general_layout(g);
    g[2].radius_m = 0;
    assert_int_equal(mn_kin_init(&kin, g), MN_ERR_RANGE);
    general_layout(g);
    g[1].roller_angle_rad = 1.6; /* >= pi/2 */
    assert_int_equal(mn_kin_init(&kin, g), MN_ERR_RANGE);
    general_layout(g);
    g[0].x_m = NAN;
    assert_int_equal(mn_kin_init(&kin, g), MN_ERR_NONFINITE);
    /* Singular: four plain wheels all rolling along x cannot observe vy. */
    const mn_wheel_geom_t plain[4] = {
        {0.2, 0.2, 0, 0, 0.05}, {0.2, -0.2, 0, 0, 0.05}, {-0.2, 0.2, 0, 0, 0.05}, {-0.2, -0.2, 0, 0, 0.05}};
    assert_int_equal(mn_kin_init(&kin, plain), MN_ERR_SINGULAR);
    /* Singular: all wheels at the same point cannot observe rotation apart from translation. */
    mn_wheel_geom_t same[4];
    general_layout(same);
    for (int i = 0; i < 4; i++) {
        same[i].x_m = 0;
        same[i].y_m = 0;
    }
    assert_int_equal(mn_kin_init(&kin, same), MN_ERR_SINGULAR);
    assert_int_equal(mn_kin_init(&kin, NULL), MN_ERR_NULL);
    assert_memory_equal(&kin, &keep, sizeof kin);

    /* run-time calls: NULL / NaN / range -> error, output untouched */
    assert_int_equal(mn_kin_init_mecanum(&kin, LX, LY, RAD), MN_OK);
    mn_wheel_speeds_t w = {{1, 2, 3, 4}}, wkeep = w;
    mn_chassis_speeds_t ch = {NAN, 0, 0}, out = {7, 8, 9}, okeep = out;
    assert_int_equal(mn_kin_inverse(&kin, &ch, &w), MN_ERR_NONFINITE);
    assert_int_equal(mn_kin_inverse(NULL, &ch, &w), MN_ERR_NULL);
    assert_int_equal(mn_kin_inverse(&kin, NULL, &w), MN_ERR_NULL);
    assert_int_equal(mn_kin_inverse(&kin, &ch, NULL), MN_ERR_NULL);
    assert_memory_equal(&w, &wkeep, sizeof w);
    mn_wheel_speeds_t wn = {{1, NAN, 3, 4}};
    assert_int_equal(mn_kin_forward(&kin, &wn, &out), MN_ERR_NONFINITE);
    assert_int_equal(mn_kin_forward(&kin, NULL, &out), MN_ERR_NULL);
    assert_int_equal(mn_kin_forward_triplet(&kin, &wn, 0, &out), MN_ERR_NONFINITE);
    assert_int_equal(mn_kin_forward_triplet(&kin, &w, 4, &out), MN_ERR_RANGE);
    assert_int_equal(mn_kin_forward_triplet(&kin, &w, 0, NULL), MN_ERR_NULL);
    assert_memory_equal(&out, &okeep, sizeof out);
    mn_real_t res = 5;
    assert_int_equal(mn_kin_residual(&kin, &wn, &res), MN_ERR_NONFINITE);
    assert_int_equal(mn_kin_residual(&kin, &w, NULL), MN_ERR_NULL);
    assert_true(res == 5);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_inverse_matches_design),
        cmocka_unit_test(test_forward_inverse_identity),
        cmocka_unit_test(test_residual_hand_formula),
        cmocka_unit_test(test_triplet_closed_forms),
        cmocka_unit_test(test_desaturate_keeps_ratios),
        cmocka_unit_test(test_bad_input),
        cmocka_unit_test(test_inverse_shared_columns),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
