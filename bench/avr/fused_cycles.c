/*
 * AVR cycle benchmark of the fused estimator (odom_fused.h) on the ATmega2560 (the master), built
 * by `make fused-cycles` (mk/core-est.mk) and run in simavr by tools/avr_cycles.c. One update costs
 * more than Timer1's 16 bits at clk/1, so Timer1 runs at clk/64: each figure is the mean number of
 * 64-cycle ticks over REPS calls (the make target multiplies by 64; resolution 64 cycles).
 *
 * Input: the run of odom_cycles.c (2 m/s, 100 Hz, a gentle turn, FL slipping every other update),
 * with the gyro angle and an accelerometer reading: slot 0 without the accelerometer, slot 1 with.
 */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/sleep.h>
#include <string.h>

#include "mecanav/odom_fused.h"

enum { REPS = 16 };
volatile uint16_t mn_bench_result[2];

static mn_kinematics_t kin;
static mn_fused_t fu;
static mn_fused_input_t in;
static mn_fused_report_t rep;
static const int16_t step_counts[4] = {1264, 1296, 1264, 1296};

static void next_input(uint8_t k, bool accel)
{
    for (uint8_t i = 0; i < 4; i++) {
        in.odom.counts[i] += step_counts[i];
        in.odom.setpoint_radps[i] = 26.5f + 0.3f * (float)i;
        in.odom.motor_cmd[i] = 0.6f;
    }
    if (k & 1) {
        in.odom.counts[0] += 290;
    }
    in.odom.gyro_rate_radps = 0.0531f;
    in.gyro_dtheta_rad = 0.000531f;
    in.gyro_dtheta_valid = true;
    in.accel_valid = accel;
    in.accel_mps2[0] = 0.01f * (float)k; /* changes every update: never "stuck" */
    in.accel_mps2[1] = -0.003f * (float)k;
}

int main(void)
{
    TCCR1A = 0;
    TCCR1B = 3; /* clk/64 */
    mn_kin_init_mecanum(&kin, 0.22f, 0.25f, 0.0762f);
    mn_fused_config_t cfg;
    mn_fused_config_default(&cfg);
    const mn_pose2d_t p0 = {0, 0, 0};
    for (uint8_t a = 0; a < 2; a++) {
        memset(&in, 0, sizeof in);
        in.odom.gyro_valid = true;
        in.odom.setpoint_valid = true;
        in.odom.motor_cmd_valid = true;
        mn_fused_init(&fu, &kin, &cfg, in.odom.counts, &p0);
        uint32_t tot = 0;
        for (uint8_t k = 0; k < REPS; k++) {
            next_input(k, a != 0);
            uint16_t t0 = TCNT1;
            mn_fused_update(&fu, &in, 0.01f, &rep);
            tot += (uint16_t)(TCNT1 - t0);
        }
        mn_bench_result[a] = (uint16_t)(tot / REPS);
    }
    cli();
    sleep_cpu();
    return 0;
}
