/* posctl_q.c's rounded integer square root (static: the source is compiled into this test) against
 * its definition, round(sqrt(n)) half up: r = floor(sqrt(n)) exactly, then r + 1 when
 * n - r^2 > r. Every n below 2^24 (the acceleration budget's and the braking ramp's arguments
 * live there) and 2^20 random 32-bit values, the powers of two and their neighbours. */
#include "../../../core/src/posctl_q.c"

#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdlib.h>
#include <math.h>
#include <cmocka.h>

static uint32_t ref_isqrt_round(uint32_t n)
{
    uint64_t r = (uint64_t)sqrt((double)n);
    while (r * r > n) {
        r--;
    }
    while ((r + 1) * (r + 1) <= n) {
        r++;
    }
    return (uint32_t)((uint64_t)n - r * r > r ? r + 1 : r);
}

static void test_isqrt_round(void **state)
{
    (void)state;
    for (uint32_t n = 0; n < (UINT32_C(1) << 24); n++) {
        if (isqrt_round(n) != ref_isqrt_round(n)) {
            fail_msg("n = %lu: %lu, want %lu", (unsigned long)n, (unsigned long)isqrt_round(n),
                     (unsigned long)ref_isqrt_round(n));
        }
    }
    for (int k = 0; k < 32; k++) {
        const uint32_t p = UINT32_C(1) << k;
        const uint32_t v[3] = {p - 1u, p, p + 1u};
        for (int i = 0; i < 3; i++) {
            assert_int_equal(isqrt_round(v[i]), ref_isqrt_round(v[i]));
        }
    }
    assert_int_equal(isqrt_round(UINT32_MAX), ref_isqrt_round(UINT32_MAX));
    srand(5);
    for (int k = 0; k < (1 << 20); k++) {
        const uint32_t n = ((uint32_t)rand() << 16) ^ (uint32_t)rand() ^ ((uint32_t)rand() << 30);
        assert_int_equal(isqrt_round(n), ref_isqrt_round(n));
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_isqrt_round),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
