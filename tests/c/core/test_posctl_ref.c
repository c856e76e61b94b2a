/* mn_posctl_reference: the current segment's point at the step's along-track position, with the
 * end waypoint's heading, checked against hand-computed points on a two-segment path. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <string.h>
#include <math.h>
#include <cmocka.h>

#include "mecanav/kinematics.h"
#include "mecanav/posctl.h"
#include "mecanav/posctl_ref.h"

static mn_kinematics_t kin;
static mn_posctl_t pc;

static int setup(void **state)
{
    (void)state;
    mn_posctl_config_t c = {1.0, 0.5, 2.0, 4.0, 3.0, 2.0, 4.0, 0.01, 0.01, 0.3, 60.0};
    if (mn_kin_init_mecanum(&kin, 0.22, 0.25, 0.0762) != MN_OK || mn_posctl_init(&pc, &c, &kin) != MN_OK) {
        return -1;
    }
    /* from (1, 1) to (4, 5) (length 5, unit (0.6, 0.8)), then to (4, 7) heading 1.0 */
    mn_pose2d_t start = {1.0, 1.0, 0.0};
    mn_pose2d_t wp[2] = {{4.0, 5.0, 0.5}, {4.0, 7.0, 1.0}};
    return mn_posctl_set_path(&pc, &start, wp, 2) == MN_OK ? 0 : -1;
}

static void test_points_on_the_segments(void **state)
{
    (void)state;
    mn_posctl_output_t out;
    memset(&out, 0, sizeof out);
    mn_pose2d_t r;
    out.target_index = 0;
    out.along_m = 2.5; /* half of segment 0: (1 + 1.5, 1 + 2) */
    assert_int_equal(mn_posctl_reference(&pc, &out, &r), MN_OK);
    assert_true(fabs(r.x_m - 2.5) < 1e-12 && fabs(r.y_m - 3.0) < 1e-12 && fabs(r.theta_rad - 0.5) < 1e-12);
    out.along_m = -1.0; /* behind A: clamped to A */
    assert_int_equal(mn_posctl_reference(&pc, &out, &r), MN_OK);
    assert_true(fabs(r.x_m - 1.0) < 1e-12 && fabs(r.y_m - 1.0) < 1e-12);
    out.target_index = 1;
    out.along_m = 9.0; /* past B of segment 1: clamped to (4, 7) */
    assert_int_equal(mn_posctl_reference(&pc, &out, &r), MN_OK);
    assert_true(fabs(r.x_m - 4.0) < 1e-12 && fabs(r.y_m - 7.0) < 1e-12 && fabs(r.theta_rad - 1.0) < 1e-12);
    out.target_index = 5; /* beyond the path (arrived): the last segment */
    out.along_m = 0.5;
    assert_int_equal(mn_posctl_reference(&pc, &out, &r), MN_OK);
    assert_true(fabs(r.x_m - 4.0) < 1e-12 && fabs(r.y_m - 5.5) < 1e-12);
}

static void test_bad_input_leaves_ref(void **state)
{
    (void)state;
    mn_posctl_output_t out;
    memset(&out, 0, sizeof out);
    mn_pose2d_t r = {7.0, 8.0, 9.0};
    assert_int_equal(mn_posctl_reference(NULL, &out, &r), MN_ERR_NULL);
    assert_int_equal(mn_posctl_reference(&pc, NULL, &r), MN_ERR_NULL);
    assert_int_equal(mn_posctl_reference(&pc, &out, NULL), MN_ERR_NULL);
    out.along_m = NAN;
    assert_int_equal(mn_posctl_reference(&pc, &out, &r), MN_ERR_NONFINITE);
    assert_true(r.x_m == 7.0 && r.y_m == 8.0 && r.theta_rad == 9.0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_points_on_the_segments),
        cmocka_unit_test(test_bad_input_leaves_ref),
    };
    return cmocka_run_group_tests(tests, setup, NULL);
}
