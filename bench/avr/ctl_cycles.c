/*
 * AVR cycle benchmark of the control modules (core/src/pid.c, pid_q.c, posctl.c, protocol.c), built for
 * the ATmega32 (slave: PID, slave frames) and the ATmega2560 (master: position controller, host
 * frames) by `make ctl-cycles` and run in simavr by tools/avr_cycles.c.
 *
 * Each figure is the mean over 20 calls measured with Timer1 at clk/1 (16-bit: every call
 * measured must stay below 65536 cycles), minus the cost of reading the timer, stored in
 * mn_bench_result[] in the order of the names printed by mk/ctl.mk.
 */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/sleep.h>
#include <math.h>
#include <string.h>

#include "mecanav/pid.h"
#include "mecanav/pid_q.h"
#include "mecanav/posctl.h"
#include "mecanav/posctl_q.h"
#include "mecanav/protocol.h"

enum { REPS = 20 };
volatile uint16_t mn_bench_result[12];
volatile int16_t v_sp[2] = {1170, -470}, v_meas[2] = {1100, -440};
volatile float v_spf[2] = {30.0f, -12.0f}, v_measf[2] = {28.5f, -11.0f};
volatile int16_t v_wq8[2] = {7680, -3072}; /* 30 and -12 rad/s in 2^-8 rad/s */

static uint16_t timer_overhead(void)
{
    uint16_t t0 = TCNT1;
    uint16_t t1 = TCNT1;
    return (uint16_t)(t1 - t0);
}

#define MEASURE(slot, setup, body)                                                               \
    do {                                                                                         \
        uint32_t tot_ = 0;                                                                       \
        for (uint8_t k_ = 0; k_ < REPS; ++k_) {                                                  \
            setup;                                                                               \
            uint16_t t0_ = TCNT1;                                                                \
            body;                                                                                \
            tot_ += (uint16_t)(TCNT1 - t0_) - ovh;                                               \
        }                                                                                        \
        mn_bench_result[slot] = (uint16_t)(tot_ / REPS);                                         \
    } while (0)

#if defined(__AVR_ATmega32__)
static mn_pid_config_t pid_cfg(void)
{
    mn_pid_config_t c;
    memset(&c, 0, sizeof c);
    c.kp = 0.02f;
    c.ki = 0.5f;
    c.kff = 0.019f;
    c.integral_max = 0.4f;
    c.out_min = -1;
    c.out_max = 1;
    c.slew_per_s = 40;
    return c;
}
#endif

int main(void)
{
    TCCR1A = 0;
    TCCR1B = 1; /* clk/1 */
    const uint16_t ovh = timer_overhead();
#if defined(__AVR_ATmega32__)
    /* slot 0: float PID, two motors (PI + feedforward + slew, the slave's configuration) */
    static mn_pid_t pid[2];
    mn_pid_config_t c = pid_cfg();
    mn_pid_init(&pid[0], &c);
    mn_pid_init(&pid[1], &c);
    float u;
    MEASURE(0, (v_measf[0] += 0.01f, v_measf[1] -= 0.01f),
            (mn_pid_step(&pid[0], v_spf[0], v_measf[0], 0.001f, &u), mn_pid_step(&pid[1], v_spf[1], v_measf[1], 0.001f, &u)));
    /* slot 1: fixed-point PID, same law and gains, two motors */
    static mn_pidq_t q[2];
    const mn_pidq_scale_t sc = {2 * 3.14159265f / (2048.0f * 15.0f) / 0.008f, 1.0f / 799.0f};
    mn_pidq_init(&q[0], &c, &sc, 0.001f);
    mn_pidq_init(&q[1], &c, &sc, 0.001f);
    MEASURE(1, (v_meas[0] += 3, v_meas[1] -= 2),
            (mn_pidq_step(&q[0], v_sp[0], v_meas[0]), mn_pidq_step(&q[1], v_sp[1], v_meas[1])));
    /* slot 2: fixed-point PID with filtered derivative and friction term, two motors */
    c.kd = 0.0002f;
    c.d_filter_tau_s = 0.003f;
    c.kfriction = 0.03f;
    c.friction_deadband_radps = 0.2f;
    mn_pidq_init(&q[0], &c, &sc, 0.001f);
    mn_pidq_init(&q[1], &c, &sc, 0.001f);
    MEASURE(2, (v_meas[0] += 3, v_meas[1] -= 2),
            (mn_pidq_step(&q[0], v_sp[0], v_meas[0]), mn_pidq_step(&q[1], v_sp[1], v_meas[1])));
    /* slot 3: encode a SLAVE_STATUS frame; slot 4: decode one setpoint frame byte by byte */
    static mn_proto_msg_t m;
    static uint8_t buf[MN_PROTO_MAX_ENCODED];
    size_t n = 0;
    memset(&m, 0, sizeof m);
    m.type = MN_MSG_SLAVE_STATUS;
    m.u.status.counts[0] = 123456;
    m.u.status.speed_radps[0] = 30.0f;
    MEASURE(3, m.seq++, mn_proto_encode(&m, buf, sizeof buf, &n));
    memset(&m, 0, sizeof m);
    m.type = MN_MSG_SLAVE_SETPOINT;
    m.u.setpoint.w_radps[0] = 30.0f;
    m.u.setpoint.flags = MN_SETPOINT_ENABLE;
    mn_proto_encode(&m, buf, sizeof buf, &n);
    static mn_proto_decoder_t dec;
    mn_proto_decoder_init(&dec);
    static mn_proto_msg_t got;
    MEASURE(4, (void)0, for (size_t i_ = 0; i_ < n; ++i_) mn_proto_decoder_push(&dec, buf[i_], &got));
    mn_bench_result[5] = (uint16_t)n;
#else
    /* slot 0: one position-controller step (3 waypoints, moving, heading changing) */
    static mn_kinematics_t kin;
    static mn_posctl_t pc;
    mn_kin_init_mecanum(&kin, 0.22f, 0.25f, 0.0762f);
    const mn_posctl_config_t pcfg = {1.0f, 1.0f, 2.0f, 4.0f, 3.0f, 2.0f, 4.0f, 0.01f, 0.01f, 0.3f, 50.0f};
    mn_posctl_init(&pc, &pcfg, &kin);
    mn_pose2d_t p = {0, 0, 0.3f};
    const mn_pose2d_t wps[3] = {{2, 1, 1}, {3, 1, 0}, {3, 2, 0}};
    mn_posctl_set_path(&pc, &p, wps, 3);
    static mn_posctl_output_t o;
    uint8_t k = 0;
    MEASURE(0, (k++, p.x_m = 0.1f * k, p.y_m = 0.05f * k, p.theta_rad = 0.3f + 0.01f * k),
            mn_posctl_step(&pc, &p, 0.01f, &o));
    /* slot 4: the same steps with the heading's cos/sin given (as the odometry carries them) */
    mn_posctl_set_path(&pc, &(mn_pose2d_t){0, 0, 0.3f}, wps, 3);
    k = 0;
    static float cth, sth;
    MEASURE(4, (k++, p.x_m = 0.1f * k, p.y_m = 0.05f * k, p.theta_rad = 0.3f + 0.01f * k,
                cth = cosf(p.theta_rad), sth = sinf(p.theta_rad)),
            mn_posctl_step_cs(&pc, &p, cth, sth, 0.01f, &o));
    /* slot 5: mean over a whole closed-loop run (3 m at 1.5 m/s, a 2 m/s^2, k 4 /s, a slight
     * offset and turn; the robot follows the command exactly), cos/sin given: accelerate,
     * cruise, brake and hold in their real proportions (300 steps of 10 ms) */
    {
        const mn_posctl_config_t rcfg = {1.5f, 2.0f, 2.0f, 4.0f, 4.0f, 4.0f, 4.0f, 0.02f, 0.05f, 0.35f, 50.0f};
        mn_posctl_init(&pc, &rcfg, &kin);
        mn_pose2d_t rp = {0, 0, 0.1f};
        const mn_pose2d_t goal = {3, 0.2f, 0};
        mn_posctl_set_path(&pc, &rp, &goal, 1);
        uint32_t tot = 0;
        for (uint16_t i = 0; i < 300; ++i) {
            const float c = cosf(rp.theta_rad), sn = sinf(rp.theta_rad);
            uint16_t t0 = TCNT1;
            mn_posctl_step_cs(&pc, &rp, c, sn, 0.01f, &o);
            tot += (uint16_t)(TCNT1 - t0) - ovh;
            rp.x_m += 0.01f * (c * o.chassis.vx_mps - sn * o.chassis.vy_mps);
            rp.y_m += 0.01f * (sn * o.chassis.vx_mps + c * o.chassis.vy_mps);
            rp.theta_rad += 0.01f * o.chassis.omega_radps;
        }
        mn_bench_result[5] = (uint16_t)(tot / 300);
    }
    /* slots 6..8: the fixed-point twin (posctl_q.h) on the same closed-loop run (same config,
     * start and goal; the robot follows the command exactly, pose in the odometry's formats):
     * 20 steps each of the acceleration-limited start (steps 0..19: vector limit with its
     * square root), cruise at vmax (steps 120..139) and the braking ramp below vmax (steps
     * 205..224: the profile's square root); the plant's float arithmetic is not measured. */
    {
        static mn_posctlq_t q;
        static mn_posctlq_output_t qo;
        static mn_posctl_output_t fo;
        const mn_posctl_config_t rcfg = {1.5f, 2.0f, 2.0f, 4.0f, 4.0f, 4.0f, 4.0f, 0.02f, 0.05f, 0.35f, 50.0f};
        mn_posctlq_init(&q, &rcfg, &kin, 0.01f);
        mn_pose2d_t rp = {0, 0, 0.1f};
        const mn_pose2d_t goal = {3, 0.2f, 0};
        mn_posctlq_set_path(&q, &rp, &goal, 1);
        static mn_qpose_t qp;
        uint32_t tot[3] = {0, 0, 0};
        for (uint16_t i = 0; i < 225; ++i) {
            mn_qpose_from_pose(&rp, &qp);
            uint16_t t0 = TCNT1;
            mn_posctlq_step(&q, &qp, &qo);
            uint16_t dt = (uint16_t)(TCNT1 - t0) - ovh;
            const uint8_t slot = i < 20 ? 0 : (i >= 120 && i < 140) ? 1 : (i >= 205) ? 2 : 3;
            if (slot < 3) {
                tot[slot] += dt;
            }
            mn_posctlq_output_to_float(&q, &qo, &fo);
            const float c = cosf(rp.theta_rad), sn = sinf(rp.theta_rad);
            rp.x_m += 0.01f * (c * fo.chassis.vx_mps - sn * fo.chassis.vy_mps);
            rp.y_m += 0.01f * (sn * fo.chassis.vx_mps + c * fo.chassis.vy_mps);
            rp.theta_rad += 0.01f * fo.chassis.omega_radps;
        }
        mn_bench_result[6] = (uint16_t)(tot[1] / 20); /* cruise */
        mn_bench_result[7] = (uint16_t)(tot[2] / 20); /* braking */
        mn_bench_result[8] = (uint16_t)(tot[0] / 20); /* acceleration-limited start */
    }
    /* slot 1: encode MASTER_TELEMETRY; slot 2: decode it byte by byte */
    static mn_proto_msg_t m;
    static uint8_t buf[MN_PROTO_MAX_ENCODED];
    size_t n = 0;
    memset(&m, 0, sizeof m);
    m.type = MN_MSG_MASTER_TELEMETRY;
    m.u.telemetry.pose.x_m = 1.5f;
    m.u.telemetry.wheel_set_radps[2] = 20.0f;
    MEASURE(1, m.seq++, mn_proto_encode(&m, buf, sizeof buf, &n));
    static mn_proto_decoder_t dec;
    mn_proto_decoder_init(&dec);
    static mn_proto_msg_t got;
    MEASURE(2, (void)0, for (size_t i_ = 0; i_ < n; ++i_) mn_proto_decoder_push(&dec, buf[i_], &got));
    mn_bench_result[3] = (uint16_t)n;
    /* slots 9..11: the master's per-tick setpoint frame to one slave. 9: the float frame
     * (mn_proto_encode_setpoint) from float speeds; 10: the same from 2^-8 rad/s integers,
     * converted to float first (what a fixed-point master pays for the float frame); 11: the
     * fixed-point frame (mn_proto_encode_setpoint_q) from the integers */
    static mn_msg_slave_setpoint_t spf;
    static mn_msg_slave_setpoint_q_t spq;
    uint8_t seq = 0;
    spf.flags = MN_SETPOINT_ENABLE;
    spq.flags = MN_SETPOINT_ENABLE;
    MEASURE(9, (seq++, spf.w_radps[0] = v_spf[0], spf.w_radps[1] = v_spf[1]),
            mn_proto_encode_setpoint(&spf, seq, buf, sizeof buf, &n));
    MEASURE(10, seq++,
            (spf.w_radps[0] = (float)v_wq8[0] * (1.0f / 256.0f), spf.w_radps[1] = (float)v_wq8[1] * (1.0f / 256.0f),
             mn_proto_encode_setpoint(&spf, seq, buf, sizeof buf, &n)));
    MEASURE(11, (seq++, spq.w_q8radps[0] = v_wq8[0], spq.w_q8radps[1] = v_wq8[1]),
            mn_proto_encode_setpoint_q(&spq, seq, buf, sizeof buf, &n));
#endif
    cli();
    sleep_cpu(); /* ends the simulation */
    for (;;) {
    }
}
