/* posctl_fixture.h - the robot and the controller configuration shared by the position
 * controller's tests (test_posctl.c, test_posctl_q.c): the reference mecanum layout and a
 * configuration every test starts from. Include after cmocka.h. */
#ifndef POSCTL_FIXTURE_H
#define POSCTL_FIXTURE_H

#include "mecanav/kinematics.h"
#include "mecanav/posctl.h"

#define LX 0.22
#define LY 0.25
#define RW 0.0762

static mn_kinematics_t kin;

static int setup_kin(void **state)
{
    (void)state;
    return mn_kin_init_mecanum(&kin, LX, LY, RW) == MN_OK ? 0 : -1;
}

static mn_posctl_config_t base_cfg(void)
{
    mn_posctl_config_t c;
    c.vmax_mps = 1.0;
    c.amax_mps2 = 0.5;
    c.omega_max_radps = 2.0;
    c.alpha_max_radps2 = 4.0;
    c.k_pos_per_s = 3.0;
    c.k_cross_per_s = 2.0;
    c.k_heading_per_s = 4.0;
    c.pos_tol_m = 0.01;
    c.heading_tol_rad = 0.01;
    c.corner_max_rad = 0.3;
    c.wheel_max_radps = 60.0;
    return c;
}

#endif /* POSCTL_FIXTURE_H */
