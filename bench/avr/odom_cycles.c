/*
 * AVR cycle benchmark of the estimation modules (odometry per mode, slip identifier, calibration
 * sample) on the ATmega2560 (the master), built by `make odom-cycles` (mk/core-est.mk) and run in
 * simavr by tools/avr_cycles.c. Each figure is the mean over REPS calls measured with Timer1 at
 * clk/1 minus the cost of reading the timer, stored in mn_bench_result[] in the order mk prints.
 *
 * Input: a 2 m/s run of the reference robot at 100 Hz (wheel ~26 rad/s, ~54 counts per update),
 * a gentle turn, setpoints and duties; the FL wheel slips 6 rad/s in every other update (the
 * identifier then names it on torque evidence), the other updates are clean. The fixed-point twin
 * runs the same inputs; its slip-id figure is split into the clean (quiet) and the slipping updates.
 */
#include <avr/io.h>
#include <avr/sleep.h>
#include <avr/interrupt.h>
#include <string.h>

#include "mecanav/calibration.h"
#include "mecanav/odometry.h"
#include "mecanav/odometry_q.h"

enum { REPS = 32 };
/* 0-3 float odometry per mode, 4 calibration sample, 5-9 fixed-point twin (odometry_q.h): modes
 * 0-2, slip-id quiet updates, slip-id slip updates; 10-12 parts (ODOM_CYCLES_PARTS) */
volatile uint16_t mn_bench_result[13];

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
static mn_odomq_t odq;
static mn_odomq_input_t inq;
static mn_odomq_report_t repq;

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
    /* slots 5-9: the fixed-point twin on the same run (gyro 0.0531 rad/s = 3480 / 2^16) */
    memset(&inq, 0, sizeof inq);
    inq.gyro_valid = true;
    inq.setpoint_valid = true;
    inq.motor_cmd_valid = true;
    inq.gyro_q16radps = 3480;
    for (uint8_t i = 0; i < 4; i++) {
        inq.counts[i] = in.counts[i];
    }
    for (uint8_t m = 0; m < MN_ODOM_MODE_COUNT; m++) {
        cfg.mode = m;
        mn_odomq_init(&odq, &kin, &cfg, inq.counts, &p0, 0.01f);
        uint32_t tq[2] = {0, 0};
        for (uint8_t k = 0; k < REPS; k++) {
            next_input(k);
            for (uint8_t i = 0; i < 4; i++) {
                inq.counts[i] = in.counts[i];
                inq.setpoint_q16radps[i] = (int32_t)(in.setpoint_radps[i] * 65536.0f);
                inq.motor_cmd_q15[i] = mn_q_duty_q15(in.motor_cmd[i]);
            }
            uint16_t t0 = TCNT1;
            mn_odomq_update(&odq, &inq, &repq);
            tq[k & 1] += (uint16_t)(TCNT1 - t0) - ovh;
        }
        if (m < MN_ODOM_SLIP_ID) {
            mn_bench_result[5 + m] = (uint16_t)((tq[0] + tq[1]) / REPS);
        } else {
            mn_bench_result[8] = (uint16_t)(tq[0] / (REPS / 2)); /* clean updates: the quiet test passes */
            mn_bench_result[9] = (uint16_t)(tq[1] / (REPS / 2)); /* FL slips: the identifier decides */
        }
    }
#ifdef ODOM_CYCLES_PARTS
    mn_pose2d_t pose = {0, 0, 0};
    mn_chassis_speeds_t tw = {2.0f, 0.1f, 0.2f}, ch;
    tot = 0;
    for (uint8_t k = 0; k < REPS; k++) {
        uint16_t t0 = TCNT1;
        mn_odom_integrate_twist(&pose, &tw, 0.01f);
        tot += (uint16_t)(TCNT1 - t0) - ovh;
    }
    mn_bench_result[10] = (uint16_t)(tot / REPS);
    tot = 0;
    for (uint8_t k = 0; k < REPS; k++) {
        uint16_t t0 = TCNT1;
        mn_kin_forward(&kin, &w, &ch);
        tot += (uint16_t)(TCNT1 - t0) - ovh;
    }
    mn_bench_result[11] = (uint16_t)(tot / REPS);
    tot = 0;
    mn_real_t res;
    for (uint8_t k = 0; k < REPS; k++) {
        uint16_t t0 = TCNT1;
        mn_kin_residual(&kin, &w, &res);
        tot += (uint16_t)(TCNT1 - t0) - ovh;
    }
    mn_bench_result[12] = (uint16_t)(tot / REPS);
#endif
    cli();
    sleep_cpu();
    return 0;
}
