/* The Arduino library's C++ classes built for the PC (g++, the same files as on the Mega) and
 * exercised once; prints "name value..." lines that tests/arduino/test_arduino.py checks against
 * independent derivations. Built with -DMN_REAL_IS_FLOAT=1 (float, as on the AVR) or without. */
#include <stdio.h>

#include "Mecanav.h"

using namespace mecanav;

static void print4(const char *name, const float *v)
{
    printf("%s %.9g %.9g %.9g %.9g\n", name, v[0], v[1], v[2], v[3]);
}

int main()
{
    MecanumKinematics kin;
    printf("kin_begin %d\n", kin.begin(0.22f, 0.25f, 0.0762f) ? 1 : 0);
    printf("kin_begin_bad %d\n", kin.begin(-0.22f, 0.25f, 0.0762f) ? 1 : 0);
    kin.begin(0.22f, 0.25f, 0.0762f);
    float w[WHEELS];
    kin.toWheels(1.0f, 0.0f, 0.0f, w);
    print4("wheels_vx", w);
    kin.toWheels(0.0f, 1.0f, 0.0f, w);
    print4("wheels_vy", w);
    kin.toWheels(0.0f, 0.0f, 1.0f, w);
    print4("wheels_omega", w);
    const float wi[WHEELS] = {10.0f, 12.0f, 11.0f, 13.0f};
    float vx, vy, om;
    kin.toChassis(wi, &vx, &vy, &om);
    printf("chassis %.9g %.9g %.9g\n", vx, vy, om);

    MecanumOdometry odom;
    const int32_t c0[WHEELS] = {0, 0, 0, 0};
    printf("odom_begin %d\n", odom.begin(kin, 512, 2, 15.0f, ODOM_WHEELS, c0) ? 1 : 0);
    const int32_t turn = 512 * 2 * 15;
    for (int k = 1; k <= 10; k++) { /* one wheel turn forward in 10 updates */
        const int32_t c[WHEELS] = {turn * k / 10, turn * k / 10, turn * k / 10, turn * k / 10};
        odom.update(c, 0.01f);
    }
    Pose2d p = odom.pose();
    printf("odom_forward %.9g %.9g %.9g\n", p.x_m, p.y_m, p.theta_rad);

    WheelPid pid;
    mn_pid_config_t pc = WheelPid::defaultConfig(50.0f);
    printf("pid_default %.9g %.9g %.9g %.9g\n", pc.kp, pc.ki, pc.kff, pc.out_max);
    pc.ki = 0.0f;
    pc.kff = 0.0f;
    pc.slew_per_s = 0.0f;
    printf("pid_begin %d\n", pid.begin(pc) ? 1 : 0);
    printf("pid_step %.9g\n", pid.step(10.0f, 4.0f, 0.001f));

    mn_posctl_config_t cc = PositionController::defaultConfig();
    printf("posctl_default %.9g %.9g %.9g %.9g %.9g %.9g\n", cc.vmax_mps, cc.amax_mps2, cc.omega_max_radps,
           cc.pos_tol_m, cc.heading_tol_rad, cc.wheel_max_radps);
    PositionController ctl;
    printf("posctl_begin %d\n", ctl.begin(kin, cc) ? 1 : 0);
    const Pose2d here = {0, 0, 0}, goal = {1.0f, 0.0f, 0.0f};
    printf("posctl_goal %d\n", ctl.setGoal(here, goal) ? 1 : 0);
    ctl.step(here, 0.01f, w);
    print4("posctl_first_step", w);
    printf("posctl_running %d\n", ctl.running() ? 1 : 0);

    ProtoLink tx, rx;
    uint8_t frame[32];
    size_t n = tx.encodeSetpoint(3.5f, -2.25f, MN_SETPOINT_ENABLE, frame, sizeof frame);
    mn_proto_msg_t m;
    int got = 0;
    for (size_t i = 0; i < n; i++) {
        got += rx.push(frame[i], m) ? 1 : 0;
    }
    printf("proto %d %u %u %.9g %.9g %u\n", got, (unsigned)m.type, (unsigned)m.seq, (double)m.u.setpoint.w_radps[0],
           (double)m.u.setpoint.w_radps[1], (unsigned)m.u.setpoint.flags);
    frame[2] ^= 0x40; /* a corrupted frame is rejected */
    for (size_t i = 0; i < n; i++) {
        got += rx.push(frame[i], m) ? 1 : 0;
    }
    printf("proto_bad %d %u\n", got, (unsigned)rx.rejected());
    return 0;
}
