/*
 * AVR cycle benchmark of the estimation modules (odometry per mode, slip identifier, calibration
 * sample) on the ATmega2560 (the master), built by `make odom-cycles` (mk/core-est.mk) and run in
 * simavr by tools/avr_cycles.c. Each figure is the mean over REPS calls measured with Timer1 at
 * clk/1 minus the cost of reading the timer, stored in mn_bench_result[] in the order mk prints.
 *
 * Input: a 2 m/s run of the reference robot at 100 Hz (wheel ~26 rad/s, ~54 counts per update),
 * a gentle turn, setpoints and duties; the FL wheel slips 6 rad/s in every other update (the
 * identifier then names it on torque evidence), the other updates are clean.
 */
#include <avr/io.h>
#include <avr/sleep.h>
#include <avr/interrupt.h>
#include <string.h>

#include "mecanav/calibration.h"
#include "mecanav/odometry.h"

enum { REPS = 32 };
volatile uint16_t mn_bench_result[8];

static uint16_t timer_overhead(void)
{
    uint16_t t0 = TCNT1;
    uint16_t t1 = TCNT1;
    return (uint16_t)(t1 - t0);
}

static mn_kinematics_t kin;
static mn_odometry_t odo;
static mn_odom_input_t in;
static mn_odom_report_t rep;

/* Counts per update of a 2 m/s run with a slight turn: consistent (d0 + d1 = d2 + d3), rotation
 * r (-d0 + d1 - d2 + d3) rad_per_count / (4 (lx + ly) dt) = 0.0531 rad/s, which the gyro reads. */
static const int16_t step_counts[4] = {1264, 1296, 1264, 1296};

static void next_input(uint8_t k)
{
    for (uint8_t i = 0; i < 4; i++) {
        in.counts[i] += step_counts[i];
        in.setpoint_radps[i] = 26.5f + 0.3f * (float)i;
        in.motor_cmd[i] = 0.6f;
    }
    if (k & 1) {
        in.counts[0] += 290; /* about 6 rad/s of slip on FL over 10 ms */
    }
    in.gyro_rate_radps = 0.0531f;
}

int main(void)
{
    TCCR1A = 0;
    TCCR1B = 1; /* clk/1 */
    const uint16_t ovh = timer_overhead();
    mn_kin_init_mecanum(&kin, 0.22f, 0.25f, 0.0762f);
    mn_odom_config_t cfg;
    mn_odom_config_default(&cfg);
    const mn_pose2d_t p0 = {0, 0, 0};
    memset(&in, 0, sizeof in);
    in.gyro_valid = true;
    in.setpoint_valid = true;
    in.motor_cmd_valid = true;
    for (uint8_t m = 0; m < MN_ODOM_MODE_COUNT; m++) {
        cfg.mode = m;
        mn_odom_init(&odo, &kin, &cfg, in.counts, &p0);
        uint32_t tot = 0;
        for (uint8_t k = 0; k < REPS; k++) {
            next_input(k);
            uint16_t t0 = TCNT1;
            mn_odom_update(&odo, &in, 0.01f, &rep);
            tot += (uint16_t)(TCNT1 - t0) - ovh;
        }
        mn_bench_result[m] = (uint16_t)(tot / REPS);
    }
    /* slot 4: one calibration sample from wheel speeds */
    mn_calib_r_t cal;
    mn_calib_r_init(&cal, 0.3323f);
    mn_wheel_speeds_t w = {{-5.0f, 5.1f, -4.9f, 5.0f}};
    uint32_t tot = 0;
    for (uint8_t k = 0; k < REPS; k++) {
        w.w_radps[1] += 0.01f;
        uint16_t t0 = TCNT1;
        mn_calib_r_add_wheels(&cal, &kin, &w, 0.8f);
        tot += (uint16_t)(TCNT1 - t0) - ovh;
    }
    mn_bench_result[4] = (uint16_t)(tot / REPS);
#ifdef ODOM_CYCLES_PARTS
    mn_pose2d_t pose = {0, 0, 0};
    mn_chassis_speeds_t tw = {2.0f, 0.1f, 0.2f}, ch;
    tot = 0;
    for (uint8_t k = 0; k < REPS; k++) {
        uint16_t t0 = TCNT1;
        mn_odom_integrate_twist(&pose, &tw, 0.01f);
        tot += (uint16_t)(TCNT1 - t0) - ovh;
    }
    mn_bench_result[5] = (uint16_t)(tot / REPS);
    tot = 0;
    for (uint8_t k = 0; k < REPS; k++) {
        uint16_t t0 = TCNT1;
        mn_kin_forward(&kin, &w, &ch);
        tot += (uint16_t)(TCNT1 - t0) - ovh;
    }
    mn_bench_result[6] = (uint16_t)(tot / REPS);
    tot = 0;
    mn_real_t res;
    for (uint8_t k = 0; k < REPS; k++) {
        uint16_t t0 = TCNT1;
        mn_kin_residual(&kin, &w, &res);
        tot += (uint16_t)(TCNT1 - t0) - ovh;
    }
    mn_bench_result[7] = (uint16_t)(tot / REPS);
#endif
    cli();
    sleep_cpu();
    return 0;
}
