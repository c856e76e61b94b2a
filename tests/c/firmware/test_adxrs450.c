/* The master's ADXRS450 rate conversion (firmware/master/adxrs450.c, portable C, compiled into
 * this test as it is): sensor LSB -> 2^-16 rad/s against the closed form
 * lsb / 80 deg/s * pi / 180 * 2^16, for every int16 reading. The bound is the header's: the
 * constant's own relative error (< 1e-6) plus the rounding of the result to one unit (0.5). */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>
#include <math.h>

#include "../../../firmware/master/adxrs450.c"

static void test_lsb_to_q16radps_matches_the_closed_form(void **state)
{
    (void)state;
    const double k = 65536.0 * 3.14159265358979323846 / 180.0 / 80.0; /* 14.2977... */
    double worst_excess = -1.0;
    for (int32_t lsb = INT16_MIN; lsb <= INT16_MAX; lsb++) {
        const double exact = (double)lsb * k;
        const double err = fabs((double)adx_lsb_to_q16radps((int16_t)lsb) - exact);
        const double bound = 0.5 + 1e-6 * fabs(exact);
        if (err - bound > worst_excess) {
            worst_excess = err - bound;
        }
    }
    assert_true(worst_excess <= 0.0);
}

static void test_lsb_to_q16radps_is_odd_and_zero_at_zero(void **state)
{
    (void)state;
    assert_int_equal(adx_lsb_to_q16radps(0), 0);
    for (int32_t lsb = 1; lsb <= INT16_MAX; lsb++) {
        assert_int_equal(adx_lsb_to_q16radps((int16_t)-lsb), -adx_lsb_to_q16radps((int16_t)lsb));
    }
    /* 80 LSB = 1 deg/s = 0.0174533 rad/s = 1143.8 units of 2^-16 rad/s */
    assert_int_equal(adx_lsb_to_q16radps(80), 1144);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_lsb_to_q16radps_matches_the_closed_form),
        cmocka_unit_test(test_lsb_to_q16radps_is_odd_and_zero_at_zero),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
