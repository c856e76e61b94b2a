/*
 * bench_odometry.c - host nanoseconds per mn_odom_update() in each mode, with the ratio to the
 * wheels-only mode measured in the same run (interleaved rounds in rotating order, median of
 * rounds).
 *
 * Input: a fixed pseudo-random log of 4096 updates at 100 Hz of the reference robot (consistent
 * motion, one wheel slipping in about a third of them, with setpoints, motor commands and gyro),
 * identical for every mode. Usage: bench_odometry [--json FILE] [--rounds N]
 */
#define _POSIX_C_SOURCE 199309L
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "mecanav/odometry.h"

#define NLOG 4096
#define LX 0.22
#define LY 0.25
#define RAD 0.0762
#define DT 0.01

static const char *mode_name[MN_ODOM_MODE_COUNT] = {"wheels", "lsq-gyro", "paper-triplet", "slip-id"};

static uint32_t lcg(uint32_t *s)
{
    *s = *s * 1664525u + 1013904223u;
    return *s >> 8;
}

static double urand(uint32_t *s, double lo, double hi)
{
    return lo + (hi - lo) * (double)lcg(s) / (double)(1u << 24);
}

static mn_odom_input_t log_in[NLOG];

static void make_log(const mn_kinematics_t *kin, double rad_per_count)
{
    uint32_t seed = 2026;
    double angle[4] = {0, 0, 0, 0};
    for (int n = 0; n < NLOG; n++) {
        mn_chassis_speeds_t v = {urand(&seed, -2, 2), urand(&seed, -2, 2), urand(&seed, -2, 2)};
        mn_wheel_speeds_t w, sp;
        mn_kin_inverse(kin, &v, &w);
        mn_chassis_speeds_t lead = {v.vx_mps * 1.05, v.vy_mps * 1.05, v.omega_radps * 1.05};
        mn_kin_inverse(kin, &lead, &sp);
        int slipping = (lcg(&seed) % 3 == 0) ? (int)(lcg(&seed) % 4) : -1;
        mn_odom_input_t *in = &log_in[n];
        memset(in, 0, sizeof *in);
        for (int i = 0; i < 4; i++) {
            double wi = w.w_radps[i] + (i == slipping ? urand(&seed, 2, 10) : 0);
            angle[i] += wi * DT;
            in->counts[i] = (int32_t)lround(angle[i] / rad_per_count);
            in->setpoint_radps[i] = sp.w_radps[i];
            double duty = wi / 52.9 + 0.1;
            in->motor_cmd[i] = duty > 1 ? 1 : (duty < -1 ? -1 : duty);
        }
        in->gyro_rate_radps = v.omega_radps;
        in->gyro_valid = true;
        in->setpoint_valid = true;
        in->motor_cmd_valid = true;
    }
}

static double now_s(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

int main(int argc, char **argv)
{
    const char *json = NULL;
    int rounds = 15;
    for (int i = 1; i < argc; i++) {
        if (strcmp(argv[i], "--json") == 0 && i + 1 < argc) {
            json = argv[++i];
        } else if (strcmp(argv[i], "--rounds") == 0 && i + 1 < argc) {
            rounds = atoi(argv[++i]);
        } else {
            fprintf(stderr, "usage: %s [--json FILE] [--rounds N]\n", argv[0]);
            return 2;
        }
    }
    if (rounds < 1 || rounds > 1000) {
        fprintf(stderr, "rounds must be 1..1000\n");
        return 2;
    }
    mn_kinematics_t kin;
    mn_odom_config_t cfg;
    if (mn_kin_init_mecanum(&kin, LX, LY, RAD) != MN_OK || mn_odom_config_default(&cfg) != MN_OK) {
        return 1;
    }
    mn_real_t rpc;
    mn_odom_rad_per_count(&cfg.encoder, &rpc);
    make_log(&kin, rpc);

    const int passes = 20; /* 20 x 4096 updates per mode per round */
    double *ns = calloc((size_t)rounds * MN_ODOM_MODE_COUNT, sizeof *ns);
    if (ns == NULL) {
        return 1;
    }
    volatile double sink = 0;
    int32_t zero[4] = {0, 0, 0, 0};
    mn_pose2d_t p0 = {0, 0, 0};
    for (int r = 0; r < rounds; r++) {
        for (int mi = 0; mi < MN_ODOM_MODE_COUNT; mi++) {
            const int m = (mi + r) % MN_ODOM_MODE_COUNT; /* rotate the order: no mode always first */
            mn_odometry_t o;
            cfg.mode = (uint8_t)m;
            mn_odom_init(&o, &kin, &cfg, zero, &p0);
            mn_odom_report_t rep;
            double t0 = now_s();
            for (int p = 0; p < passes; p++) {
                mn_odom_reset(&o, zero, &p0);
                for (int n = 0; n < NLOG; n++) {
                    if (mn_odom_update(&o, &log_in[n], DT, &rep) != MN_OK) {
                        fprintf(stderr, "update failed\n");
                        return 1;
                    }
                }
                sink += o.pose.x_m;
            }
            double t1 = now_s();
            ns[r * MN_ODOM_MODE_COUNT + m] = (t1 - t0) * 1e9 / ((double)passes * NLOG);
        }
    }
    double med[MN_ODOM_MODE_COUNT];
    double *col = calloc((size_t)rounds, sizeof *col);
    for (int m = 0; m < MN_ODOM_MODE_COUNT; m++) {
        for (int r = 0; r < rounds; r++) {
            col[r] = ns[r * MN_ODOM_MODE_COUNT + m];
        }
        qsort(col, (size_t)rounds, sizeof *col, cmp_double);
        med[m] = col[rounds / 2];
    }
    printf("odometry update, host, median of %d interleaved rounds x %d updates (incl. report):\n", rounds,
           passes * NLOG);
    printf("%-14s %10s %12s\n", "mode", "ns/update", "vs wheels");
    for (int m = 0; m < MN_ODOM_MODE_COUNT; m++) {
        printf("%-14s %10.1f %11.2fx\n", mode_name[m], med[m], med[m] / med[0]);
    }
    if (json != NULL) {
        FILE *f = fopen(json, "w");
        if (f == NULL) {
            perror(json);
            return 1;
        }
        fprintf(f, "{\"benchmark\": \"odometry_update\", \"unit\": \"ns\", \"rounds\": %d, \"updates_per_round\": %d, "
                   "\"baseline\": \"wheels\", \"modes\": {",
                rounds, passes * NLOG);
        for (int m = 0; m < MN_ODOM_MODE_COUNT; m++) {
            fprintf(f, "%s\"%s\": {\"ns_per_update\": %.2f, \"ratio_vs_wheels\": %.3f}", m ? ", " : "", mode_name[m],
                    med[m], med[m] / med[0]);
        }
        fprintf(f, "}}\n");
        fclose(f);
    }
    free(col);
    free(ns);
    return sink == 12345.678 ? 3 : 0;
}
