/*
 * firmware/slave/slave.c - ATmega32 slave: two wheels' RPM loops (the paper's lower layer).
 *
 * Every 1 ms tick (Timer2):
 *   1. RPM loop (marker PC0 high): encoder snapshot -> 32-bit counts -> wheel speed over a
 *      SLV_SPEED_WINDOW-tick window -> core integer PID (mn_pidq_step, pid_q.h: the float
 *      mn_pid_step costs ~3000 cycles a motor here) per motor -> PWM counts and DIR.
 *   2. link: feed received bytes to the core protocol decoder; each valid SLAVE_SETPOINT frame
 *      (float rad/s) or SLAVE_SETPOINT_Q frame (int16 2^-8 rad/s, converted in integers by
 *      mn_pidq_q8_to_lsb) updates the setpoints (flags ENABLE / BRAKE / RESET_PID) and is answered with a
 *      SLAVE_STATUS frame (counts, speeds, commands, faults, ack_seq) in the next tick: decoding
 *      and encoding in the same tick would not fit the 1 ms period at 2 m/s (measured).
 *      Traction control (core mn_trc_step, integers) runs on every motor in every tick; its
 *      torque cap limits the PID's duty when the setpoint frame carries MN_SETPOINT_TRACTION,
 *      and then its slip flags reach the master as MN_FAULT_SLIP in the next status.
 *   3. link watchdog: no valid setpoint for SLV_LINK_TIMEOUT_MS -> brake both motors, reset the
 *      PIDs, LED on, MN_FAULT_WATCHDOG set; the next setpoint with ENABLE resumes.
 * Without ENABLE the motors coast (PWM 0); with BRAKE they are braked (BRAKE wins).
 * Same image on both slaves; the master knows which slave sits on which of its UARTs.
 */
#include <stddef.h>

#include "fwlink.h"
#include "hal/hal.h"
#include "mecanav/pid_q.h"
#include "slave_config.h"
#include "slave_diag.h"

fw_slave_diag_t fw_slave_diag; /* read by name by the harnesses (slave_diag.h) */

typedef struct slave {
    mn_pidq_t pid[HAL_MOTOR_COUNT];
    mn_trc_t trc[HAL_MOTOR_COUNT];
    bool traction;  /* MN_SETPOINT_TRACTION of the last setpoint: apply the caps */
    uint8_t trc_events; /* MN_TRC_SLIP_* since the last status */
    int16_t raw_prev[HAL_MOTOR_COUNT];
    int32_t counts[HAL_MOTOR_COUNT];
    int16_t hist[SLV_SPEED_WINDOW][HAL_MOTOR_COUNT]; /* counts (low 16 bits) a window ago */
    uint8_t hist_pos;
    int16_t speed[HAL_MOTOR_COUNT];    /* input units (SLV_RADPS_PER_UNIT) */
    int16_t pwm[HAL_MOTOR_COUNT];      /* output units: PWM counts, +-HAL_MOTOR_DUTY_MAX */
    int16_t setpoint[HAL_MOTOR_COUNT]; /* input units */
    mn_pidq_scale_t scale;
    uint16_t q8_k; /* mn_pidq_q8_factor(scale): 2^-8 rad/s -> input units */
    bool enabled;
    uint8_t coast; /* bit m: motor m coasts while enabled (MN_SETPOINT_COAST_M0/M1) */
    bool watchdog; /* braked by the link watchdog */
    uint16_t since_setpoint_ms;
    uint8_t faults; /* MN_FAULT_*, latched until reported */
    uint8_t ack_seq;
    bool status_due;   /* a setpoint was applied: answer it in the next tick */
    uint16_t rx_errors_seen;
    fw_link_t link;
    mn_proto_msg_t msg; /* one message buffer (the union is ~200 B: not on the 2 KB stack) */
} slave_t;

static slave_t g;

static void stop_all(bool brake)
{
    for (uint8_t m = 0; m < HAL_MOTOR_COUNT; m++) {
        if (brake) {
            hal_motor_brake(m);
        } else {
            hal_motor_set(m, 0);
        }
        g.pwm[m] = 0;
        (void)mn_pidq_reset(&g.pid[m], 0);
        (void)mn_trc_reset(&g.trc[m], 0);
    }
    g.enabled = false;
}

static inline void rpm_motor(uint8_t m, int16_t raw)
{
    /* 16-bit window arithmetic is exact: a window holds far fewer than 32768 counts */
    int16_t delta = (int16_t)(raw - g.raw_prev[m]);
    g.raw_prev[m] = raw;
    g.counts[m] += delta;
    int16_t now = (int16_t)g.counts[m];
    int16_t window = (int16_t)(now - g.hist[g.hist_pos][m]);
    g.hist[g.hist_pos][m] = now;
    hal_encoder_speed_hint(m, (int16_t)(window / (int16_t)SLV_SPEED_WINDOW));
    int16_t v = (int16_t)(window * SLV_SPEED_SUBUNITS);
    g.speed[m] = v > SLV_INPUT_MAX ? SLV_INPUT_MAX : (v < -SLV_INPUT_MAX ? -SLV_INPUT_MAX : v);
    if (g.enabled && !(g.coast & (1u << m))) {
        const int32_t i_before = g.pid[m].integral_q;
        const int16_t req = mn_pidq_step(&g.pid[m], g.setpoint[m], g.speed[m]);
        int16_t lim = mn_trc_step(&g.trc[m], req, g.speed[m]);
        g.trc_events |= g.trc[m].slip;
        if (!g.traction) {
            g.trc[m].u_prev = req; /* judged, not applied: its torque model follows what is applied */
            lim = req;
        }
        if (lim != req) {
            /* capped: the PID keeps its integral (no wind-up), its slew follows the cap */
            g.pid[m].integral_q = i_before;
            g.pid[m].out_q = (int32_t)lim * ((int32_t)1 << g.pid[m].shift);
            g.pid[m].out_lsb = lim;
            g.pwm[m] = lim;
        } else {
            g.pwm[m] = req;
        }
        hal_motor_set(m, g.pwm[m]);
    }
}

static void rpm_loop(void)
{
    int16_t raw[HAL_MOTOR_COUNT];
    hal_encoder_read(raw);
    rpm_motor(0, raw[0]);
    rpm_motor(1, raw[1]);
    g.hist_pos = (uint8_t)((g.hist_pos + 1u) & (SLV_SPEED_WINDOW - 1u));
}

static mn_real_t __attribute__((noinline)) to_radps(int32_t units) { return (mn_real_t)units * SLV_RADPS_PER_UNIT; }

static mn_real_t __attribute__((noinline)) to_duty(int32_t pwm)
{
    return (mn_real_t)pwm * (mn_real_t)(1.0 / HAL_MOTOR_DUTY_MAX);
}

static void send_status(void)
{
    mn_msg_slave_status_t *st = &g.msg.u.status;
    g.msg.type = MN_MSG_SLAVE_STATUS;
    st->counts[0] = g.counts[0];
    st->counts[1] = g.counts[1];
    st->speed_radps[0] = to_radps(g.speed[0]);
    st->speed_radps[1] = to_radps(g.speed[1]);
    st->command[0] = to_duty(g.pwm[0]);
    st->command[1] = to_duty(g.pwm[1]);
    uint16_t rx_err = (uint16_t)(hal_uart_rx_errors(0) + g.link.rejected);
    fw_slave_diag.rejects = rx_err;
    if (rx_err != g.rx_errors_seen) {
        g.rx_errors_seen = rx_err;
        g.faults |= MN_FAULT_BAD_FRAME;
    }
    st->faults = (uint8_t)(g.faults | (g.watchdog ? MN_FAULT_WATCHDOG : 0) | (hal_motor_faults() ? MN_FAULT_THERMAL : 0) |
                           ((g.traction && g.trc_events) ? MN_FAULT_SLIP : 0));
    g.trc_events = 0;
    st->ack_seq = g.ack_seq;
    uint8_t frame[40]; /* status: 34 B on the wire */
    uint8_t n = fw_link_encode(&g.link, &g.msg, frame, sizeof frame);
    if (n > 0 && hal_uart_write(0, frame, n)) {
        g.faults = 0; /* latched bits reported */
    }
}

static void link_service(void)
{
    if (g.status_due) {
        g.status_due = false;
        send_status();
    }
    int16_t c;
    while ((c = hal_uart_getc(0)) >= 0) {
        if (fw_link_push(&g.link, (uint8_t)c, &g.msg) != MN_PROTO_MSG) {
            continue;
        }
        uint8_t flags;
        int16_t lsb[HAL_MOTOR_COUNT];
        if (g.msg.type == MN_MSG_SLAVE_SETPOINT_Q) {
            const mn_msg_slave_setpoint_q_t *sp = &g.msg.u.setpoint_q;
            flags = sp->flags;
            for (uint8_t m = 0; m < HAL_MOTOR_COUNT; m++) {
                lsb[m] = mn_pidq_q8_to_lsb(g.q8_k, sp->w_q8radps[m]);
            }
        } else if (g.msg.type == MN_MSG_SLAVE_SETPOINT) {
            const mn_msg_slave_setpoint_t *sp = &g.msg.u.setpoint;
            flags = sp->flags;
            for (uint8_t m = 0; m < HAL_MOTOR_COUNT; m++) {
                lsb[m] = 0;
                (void)mn_pidq_speed_lsb(&g.scale, sp->w_radps[m], &lsb[m]);
            }
        } else {
            continue;
        }
        fw_slave_diag.setpoints++;
        g.since_setpoint_ms = 0;
        g.watchdog = false;
        g.ack_seq = g.msg.seq;
        if (flags & MN_SETPOINT_RESET_PID) {
            for (uint8_t m = 0; m < HAL_MOTOR_COUNT; m++) {
                (void)mn_pidq_reset(&g.pid[m], g.pwm[m]);
            }
        }
        g.traction = (flags & MN_SETPOINT_TRACTION) != 0;
        if (flags & MN_SETPOINT_BRAKE) {
            stop_all(true);
        } else if (flags & MN_SETPOINT_ENABLE) {
            for (uint8_t m = 0; m < HAL_MOTOR_COUNT; m++) {
                const int16_t v = lsb[m];
                g.setpoint[m] = v > SLV_INPUT_MAX ? SLV_INPUT_MAX : (v < -SLV_INPUT_MAX ? -SLV_INPUT_MAX : v);
            }
            g.enabled = true;
            /* a coasting motor: PWM 0, its PID at rest (it resumes from 0 when the bit clears) */
            const uint8_t coast = (uint8_t)(((flags & MN_SETPOINT_COAST_M0) ? 1u : 0u) | ((flags & MN_SETPOINT_COAST_M1) ? 2u : 0u));
            if (coast != g.coast) {
                for (uint8_t m = 0; m < HAL_MOTOR_COUNT; m++) {
                    if (coast & (1u << m)) {
                        hal_motor_set(m, 0);
                        g.pwm[m] = 0;
                        (void)mn_pidq_reset(&g.pid[m], 0);
                    }
                }
                g.coast = coast;
            }
            hal_led(false);
        } else {
            stop_all(false);
        }
        g.status_due = true;
    }
}

int main(void)
{
    hal_init();
    mn_pid_config_t cfg;
    slv_pid_config(&cfg);
    g.scale.speed_lsb_radps = SLV_RADPS_PER_UNIT;
    g.scale.output_lsb = (mn_real_t)(1.0 / HAL_MOTOR_DUTY_MAX);
    const mn_status_t q8_st = mn_pidq_q8_factor(&g.scale, &g.q8_k);
    mn_trc_config_t tcfg;
    const mn_status_t trc_st = slv_traction_config(&tcfg, (mn_real_t)(1.0 / HAL_MOTOR_DUTY_MAX));
    for (uint8_t m = 0; m < HAL_MOTOR_COUNT; m++) {
        if (q8_st != MN_OK || trc_st != MN_OK || mn_pidq_init(&g.pid[m], &cfg, &g.scale, SLV_DT_S) != MN_OK ||
            mn_trc_init(&g.trc[m], &tcfg) != MN_OK) {
            for (;;) {
                hal_led(true); /* configuration rejected: stay braked, the watchdog resets us */
            }
        }
    }
    fw_link_init(&g.link);
    g.since_setpoint_ms = SLV_LINK_TIMEOUT_MS + 1u;
    g.watchdog = true;
    stop_all(true);
    hal_led(true);
    hal_uart_init(HAL_SLV_UART, HAL_SLV_UART_BAUD);
    hal_tick_start();
    (void)hal_tick_wait(); /* calibration: one whole tick with nothing else running */
    fw_slave_diag.idle_spins_full = hal_tick_wait();
    hal_wdt_start();
    hal_irq_enable();
    uint32_t spins_sum = 0;
    uint16_t spins_n = 0;
    for (;;) {
        spins_sum += hal_tick_wait();
        if (++spins_n == HAL_SLV_TICK_HZ && fw_slave_diag.idle_spins_full) {
            uint32_t idle = spins_sum / fw_slave_diag.idle_spins_full; /* permille: 1000 ticks */
            fw_slave_diag.load_permille = (uint16_t)(idle >= 1000u ? 0u : 1000u - idle);
            spins_sum = 0;
            spins_n = 0;
        }
        hal_mark(0, true);
        rpm_loop();
        hal_mark(0, false);
        hal_mark(1, true);
        link_service();
        hal_mark(1, false);
        if (g.since_setpoint_ms <= SLV_LINK_TIMEOUT_MS) {
            g.since_setpoint_ms++;
        } else if (!g.watchdog) {
            stop_all(true); /* lost the master */
            g.watchdog = true;
            fw_slave_diag.watchdog_trips++;
            hal_led(true);
        }
        if (hal_tick_overrun()) {
            g.faults |= MN_FAULT_LOOP_OVERRUN;
            fw_slave_diag.overruns++;
        }
        hal_wdt_kick();
    }
}
