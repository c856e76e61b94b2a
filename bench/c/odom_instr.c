/*
 * bench/c/odom_instr.c - fixed workload for counting instructions per odometry update.
 *
 * `bench_odom_instr MODE N` runs N updates of mn_odom_update() in MODE (0 wheels, 1 lsq-gyro,
 * 2 paper-triplet, 3 slip-id) on deterministic data: chassis speeds (1.5 m/s, 0.2 m/s, 0.3 rad/s)
 * through mn_kin_inverse at 100 Hz, with front-left slipping +4 rad/s in every other block of 50
 * updates (so the slip paths run half of the time). It prints the final pose; it times nothing.
 * mecanav.bench runs it under `valgrind --tool=callgrind --toggle-collect=mn_odom_update`, twice
 * (N and 2N), and takes the difference over N: instructions per update, independent of machine
 * load and of the set-up cost.
 */
#if defined(__has_include)
#if __has_include("mecanav/odometry.h")
#define MN_HAVE_ODOMETRY 1
#endif
#endif

#include <stdio.h>
#include <stdlib.h>

#ifdef MN_HAVE_ODOMETRY
#include "mecanav/kinematics.h"
#include "mecanav/odometry.h"

int main(int argc, char **argv)
{
    if (argc != 3) {
        fprintf(stderr, "usage: %s MODE(0..3) N\n", argv[0]);
        return 2;
    }
    const int mode = atoi(argv[1]);
    const long n = atol(argv[2]);
    if (mode < 0 || mode >= MN_ODOM_MODE_COUNT || n < 1) {
        fprintf(stderr, "bad MODE or N\n");
        return 2;
    }
    mn_kinematics_t kin;
    mn_odom_config_t cfg;
    mn_odometry_t odom;
    if (mn_kin_init_mecanum(&kin, 0.22, 0.25, 0.0762) != MN_OK || mn_odom_config_default(&cfg) != MN_OK) {
        return 1;
    }
    cfg.mode = (uint8_t)mode;
    mn_real_t rad_per_count = 0;
    if (mn_odom_rad_per_count(&cfg.encoder, &rad_per_count) != MN_OK) {
        return 1;
    }
    const mn_chassis_speeds_t cs = {1.5, 0.2, 0.3};
    mn_wheel_speeds_t ws;
    if (mn_kin_inverse(&kin, &cs, &ws) != MN_OK) {
        return 1;
    }
    const double dt = 0.01;
    double angle[MN_WHEEL_COUNT] = {0, 0, 0, 0};
    int32_t counts[MN_WHEEL_COUNT] = {0, 0, 0, 0};
    const mn_pose2d_t start = {0, 0, 0};
    if (mn_odom_init(&odom, &kin, &cfg, counts, &start) != MN_OK) {
        return 1;
    }
    mn_odom_input_t in;
    in.gyro_valid = true;
    in.setpoint_valid = true;
    in.motor_cmd_valid = true;
    mn_odom_report_t rep;
    for (long k = 1; k <= n; k++) {
        const int slipping = (k / 50) % 2;
        for (int i = 0; i < MN_WHEEL_COUNT; i++) {
            double w = ws.w_radps[i] + ((slipping && i == MN_WHEEL_FL) ? 4.0 : 0.0);
            angle[i] += w * dt;
            counts[i] = (int32_t)(angle[i] / rad_per_count);
            in.setpoint_radps[i] = ws.w_radps[i];
            in.motor_cmd[i] = ws.w_radps[i] / 60.0 + ((slipping && i == MN_WHEEL_FL) ? 0.2 : 0.0);
            in.counts[i] = counts[i];
        }
        in.gyro_rate_radps = cs.omega_radps;
        if (mn_odom_update(&odom, &in, dt, &rep) != MN_OK) {
            fprintf(stderr, "update %ld failed\n", k);
            return 1;
        }
    }
    mn_pose2d_t p;
    mn_odom_get_pose(&odom, &p);
    printf("mode %d, %ld updates: x %.4f y %.4f theta %.4f\n", mode, n, (double)p.x_m, (double)p.y_m,
           (double)p.theta_rad);
    return 0;
}
#else
int main(void)
{
    puts("odometry not in this build (core/include/mecanav/odometry.h missing)");
    return 3;
}
#endif
