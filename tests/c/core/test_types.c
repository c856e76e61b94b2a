/* Status names: every code has its own, non-empty name. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <string.h>
#include <cmocka.h>

#include "mecanav/mn_types.h"

static void test_status_names_distinct(void **state)
{
    (void)state;
    const char *names[MN_ERR_OVERFLOW + 1];
    for (int s = MN_OK; s <= MN_ERR_OVERFLOW; ++s) {
        names[s] = mn_status_str((mn_status_t)s);
        assert_non_null(names[s]);
        assert_true(strlen(names[s]) > 0);
        for (int t = 0; t < s; ++t) {
            assert_string_not_equal(names[s], names[t]);
        }
    }
    assert_string_equal(mn_status_str((mn_status_t)99), "unknown status");
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_status_names_distinct),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
