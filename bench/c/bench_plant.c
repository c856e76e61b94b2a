/*
 * bench_plant.c - plant substeps per second on one core (goal: >= 1,000,000, i.e. >= 100x
 * real time at a 10 kHz step), with the ratio to a baseline measured in the same run: a bare
 * planar rigid body (the plant's chassis update alone, four constant wheel forces, the same
 * Euler scheme) over the same number of substeps. The scenario is a drive with a slip patch, at the SIL's
 * 10 kHz step (2 substeps of 50 us each).
 * Usage: bench_plant [--json FILE]   prints the table; with --json also writes the figures as one
 * JSON object (the benchmark report reads that file, not the table).
 */
#define _POSIX_C_SOURCE 199309L
#include <math.h>
#include <stdio.h>
#include <string.h>
#include <time.h>

#include "mecanav/plant.h"

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static mnp_plant_t g_plant;

/* baseline: the chassis part of a substep only */
typedef struct body {
    double x, y, th, vx, vy, w;
} body_t;

static void body_step(body_t *b, const double f[4][2], const double pos[4][2], double m, double iz, double h)
{
    double c = cos(b->th), s = sin(b->th);
    double fx = 0, fy = 0, tz = 0;
    for (int i = 0; i < 4; ++i) {
        fx += f[i][0];
        fy += f[i][1];
        tz += pos[i][0] * f[i][1] - pos[i][1] * f[i][0];
    }
    double ax = (c * fx - s * fy) / m, ay = (s * fx + c * fy) / m;
    double vx1 = b->vx + ax * h, vy1 = b->vy + ay * h, w1 = b->w + tz / iz * h;
    b->x += 0.5 * (b->vx + vx1) * h;
    b->y += 0.5 * (b->vy + vy1) * h;
    b->th += 0.5 * (b->w + w1) * h;
    b->vx = vx1;
    b->vy = vy1;
    b->w = w1;
}

/* The two plant modes' labels, in the table and as JSON keys. */
static const char *const k_mode_label[2] = {"plant, edge times recorded (PIL)", "plant, counts only (SIL)"};

int main(int argc, char **argv)
{
    const char *json = NULL;
    for (int i = 1; i < argc; ++i) {
        if (strcmp(argv[i], "--json") == 0 && i + 1 < argc) {
            json = argv[++i];
        } else {
            fprintf(stderr, "usage: %s [--json FILE]\n", argv[0]);
            return 2;
        }
    }
    mnp_params_t p;
    mnp_params_default(&p);
    mnp_floor_t fl;
    mnp_floor_init(&fl, 0.7);
    mnp_floor_add_rect(&fl, 0.5, 0.0, 1.5, 1.0, 0.15);
    const double dt = 1e-4; /* SIL step */
    const long steps = 400000; /* 40 s simulated */
    unsigned long substeps = (unsigned long)steps * (unsigned long)ceil(dt / p.substep_s - 1e-9);

    double t_plant[2];
    for (int mode = 0; mode < 2; ++mode) {
        p.record_edges = mode == 0; /* 1: PIL (edge times), 0: SIL (counts only) */
        mnp_inputs_t in;
        mnp_inputs_idle(&in, 24.0);
        double t0 = now_s();
        mnp_init(&g_plant, &p, &fl, 1, NULL);
        for (long k = 0; k < steps; ++k) {
            /* change the command every 0.5 s: forward, strafe, turn, brake */
            long phase = (k / 5000) % 4;
            for (int i = 0; i < 4; ++i) {
                double d = phase == 0 ? 0.6 : phase == 1 ? ((i == 0 || i == 3) ? -0.5 : 0.5)
                         : phase == 2 ? ((i & 1) ? 0.4 : -0.4) : 0.0;
                in.motor[i].pwm_duty = fabs(d);
                in.motor[i].dir = d >= 0.0;
                in.motor[i].brake = phase == 3;
            }
            if (mnp_step(&g_plant, &in, dt) != MN_OK) {
                fprintf(stderr, "mnp_step failed\n");
                return 1;
            }
        }
        t_plant[mode] = now_s() - t0;
    }

    body_t b = {0, 0, 0, 0, 0, 0};
    double f[4][2] = {{1.0, -0.5}, {1.0, 0.5}, {1.0, 0.5}, {1.0, -0.5}};
    double pos[4][2] = {{0.22, 0.25}, {0.22, -0.25}, {-0.22, 0.25}, {-0.22, -0.25}};
    double t0 = now_s();
    for (unsigned long k = 0; k < substeps; ++k) {
        f[0][1] = -0.5 + 1e-9 * (double)(k & 7); /* keep the compiler from hoisting the sums */
        body_step(&b, f, pos, 20.0, 1.3, p.substep_s);
    }
    double t_base = now_s() - t0;

    double sps = (double)substeps / t_plant[0];
    double sps_ne = (double)substeps / t_plant[1];
    double sps_base = (double)substeps / t_base;
    printf("bench_plant: %lu substeps of %.0f us (%.1f s simulated, %.0f Hz steps)\n", substeps,
           p.substep_s * 1e6, (double)steps * dt, 1.0 / dt);
    for (int mode = 0; mode < 2; ++mode) {
        const double r = mode == 0 ? sps : sps_ne;
        printf("  %-32s: %10.0f substeps/s  %6.1f ns/substep  %5.0fx real time\n", k_mode_label[mode], r, 1e9 / r,
               r * p.substep_s);
    }
    printf("  baseline, rigid body only       : %10.0f substeps/s  %6.1f ns/substep\n", sps_base, 1e9 / sps_base);
    printf("  ratio plant / baseline cost     : %.1f (PIL), %.1f (SIL)\n", sps_base / sps, sps_base / sps_ne);
    const int met = sps >= 1e6 && sps_ne >= 1e6;
    printf("  goal >= 1000000 substeps/s      : %s  (final x = %.2f m, baseline x = %.3g)\n", met ? "met" : "NOT met",
           g_plant.pose.x_m, b.x);
    if (json != NULL) {
        FILE *out = fopen(json, "w");
        if (out == NULL) {
            perror(json);
            return 1;
        }
        fprintf(out, "{\"substeps\": %lu, \"substep_s\": %.9g, \"simulated_s\": %.6g, \"step_s\": %.9g,\n", substeps,
                p.substep_s, (double)steps * dt, dt);
        fprintf(out, " \"plant_substeps_per_s\": {\"%s\": %.0f, \"%s\": %.0f},\n", k_mode_label[0], sps, k_mode_label[1],
                sps_ne);
        fprintf(out, " \"baseline_substeps_per_s\": %.0f, \"goal_substeps_per_s\": 1000000, \"goal_met\": %s,\n", sps_base,
                met ? "true" : "false");
        fprintf(out, " \"final_x_m\": %.6f}\n", g_plant.pose.x_m);
        fclose(out);
    }
    return 0;
}
