/*
 * firmware/slave/slave.c - ATmega32 slave: two wheels' RPM loops (the paper's lower layer).
 *
 * Every 1 ms tick (Timer2):
 *   1. RPM loop (marker PC0 high): encoder snapshot -> 32-bit counts -> wheel speed over a
 *      SLV_SPEED_WINDOW-tick window -> core PID (mn_pid_step) per motor -> PWM duty/DIR.
 *   2. link: feed received bytes to the core protocol decoder; each valid SLAVE_SETPOINT frame
 *      updates the setpoints (flags ENABLE / BRAKE / RESET_PID) and is answered at once with a
 *      SLAVE_STATUS frame (counts, speeds, commands, faults, ack_seq).
 *   3. link watchdog: no valid setpoint for SLV_LINK_TIMEOUT_MS -> brake both motors, reset the
 *      PIDs, LED on, MN_FAULT_WATCHDOG set; the next setpoint with ENABLE resumes.
 * Without ENABLE the motors coast (PWM 0); with BRAKE they are braked (BRAKE wins).
 * Same image on both slaves; the master knows which slave sits on which of its UARTs.
 */
#include <stddef.h>

#include "fwlink.h"
#include "hal/hal.h"
#include "mecanav/pid.h"
#include "slave_config.h"

typedef struct slave {
    mn_pid_t pid[HAL_MOTOR_COUNT];
    int16_t raw_prev[HAL_MOTOR_COUNT];
    int32_t counts[HAL_MOTOR_COUNT];
    int32_t hist[SLV_SPEED_WINDOW][HAL_MOTOR_COUNT]; /* counts SLV_SPEED_WINDOW ticks ago */
    uint8_t hist_pos;
    mn_real_t speed_radps[HAL_MOTOR_COUNT];
    mn_real_t duty[HAL_MOTOR_COUNT];
    mn_real_t setpoint_radps[HAL_MOTOR_COUNT];
    bool enabled;
    bool watchdog; /* braked by the link watchdog */
    uint16_t since_setpoint_ms;
    uint8_t faults; /* MN_FAULT_*, latched until reported */
    uint8_t ack_seq;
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
        g.duty[m] = 0;
        (void)mn_pid_reset(&g.pid[m], 0);
    }
    g.enabled = false;
}

static void rpm_loop(void)
{
    int16_t raw[HAL_MOTOR_COUNT];
    hal_encoder_read(raw);
    int32_t *old = g.hist[g.hist_pos];
    for (uint8_t m = 0; m < HAL_MOTOR_COUNT; m++) {
        g.counts[m] += (int16_t)(raw[m] - g.raw_prev[m]);
        g.raw_prev[m] = raw[m];
        int16_t window = (int16_t)(g.counts[m] - old[m]);
        old[m] = g.counts[m];
        g.speed_radps[m] = (mn_real_t)window * SLV_RADPS_PER_WINDOW_COUNT;
        if (g.enabled) {
            mn_real_t u = 0;
            hal_mark(1, m == 0);
            mn_status_t st = mn_pid_step(&g.pid[m], g.setpoint_radps[m], g.speed_radps[m], SLV_DT_S, &u);
            hal_mark(1, false);
            if (st == MN_OK) {
                g.duty[m] = u;
            }
            hal_motor_set(m, (int16_t)(g.duty[m] * (mn_real_t)HAL_MOTOR_DUTY_MAX));
        }
    }
    g.hist_pos = (uint8_t)((g.hist_pos + 1u) % SLV_SPEED_WINDOW);
}

static void send_status(void)
{
    mn_msg_slave_status_t *st = &g.msg.u.status;
    g.msg.type = MN_MSG_SLAVE_STATUS;
    for (uint8_t m = 0; m < HAL_MOTOR_COUNT; m++) {
        st->counts[m] = g.counts[m];
        st->speed_radps[m] = g.speed_radps[m];
        st->command[m] = g.duty[m];
    }
    uint16_t rx_err = (uint16_t)(hal_uart_rx_errors(0) + g.link.rejected);
    if (rx_err != g.rx_errors_seen) {
        g.rx_errors_seen = rx_err;
        g.faults |= MN_FAULT_BAD_FRAME;
    }
    st->faults = (uint8_t)(g.faults | (g.watchdog ? MN_FAULT_WATCHDOG : 0) | (hal_motor_faults() ? MN_FAULT_THERMAL : 0));
    st->ack_seq = g.ack_seq;
    uint8_t frame[40]; /* status: 34 B on the wire */
    uint8_t n = fw_link_encode(&g.link, &g.msg, frame, sizeof frame);
    if (n > 0 && hal_uart_write(0, frame, n)) {
        g.faults = 0; /* latched bits reported */
    }
}

static void link_service(void)
{
    int16_t c;
    while ((c = hal_uart_getc(0)) >= 0) {
        if (fw_link_push(&g.link, (uint8_t)c, &g.msg) != MN_PROTO_MSG || g.msg.type != MN_MSG_SLAVE_SETPOINT) {
            continue;
        }
        const mn_msg_slave_setpoint_t *sp = &g.msg.u.setpoint;
        g.since_setpoint_ms = 0;
        g.watchdog = false;
        g.ack_seq = g.msg.seq;
        if (sp->flags & MN_SETPOINT_RESET_PID) {
            for (uint8_t m = 0; m < HAL_MOTOR_COUNT; m++) {
                (void)mn_pid_reset(&g.pid[m], 0);
            }
        }
        if (sp->flags & MN_SETPOINT_BRAKE) {
            stop_all(true);
        } else if (sp->flags & MN_SETPOINT_ENABLE) {
            g.setpoint_radps[0] = sp->w_radps[0];
            g.setpoint_radps[1] = sp->w_radps[1];
            g.enabled = true;
            hal_led(false);
        } else {
            stop_all(false);
        }
        send_status();
    }
}

int main(void)
{
    hal_init();
    mn_pid_config_t cfg;
    slv_pid_config(&cfg);
    for (uint8_t m = 0; m < HAL_MOTOR_COUNT; m++) {
        (void)mn_pid_init(&g.pid[m], &cfg);
    }
    fw_link_init(&g.link);
    g.since_setpoint_ms = SLV_LINK_TIMEOUT_MS + 1u;
    g.watchdog = true;
    stop_all(true);
    hal_led(true);
    hal_uart_init(HAL_SLV_UART, HAL_SLV_UART_BAUD);
    hal_tick_start();
    hal_wdt_start();
    hal_irq_enable();
    for (;;) {
        hal_tick_wait();
        hal_mark(0, true);
        rpm_loop();
        hal_mark(0, false);
        link_service();
        if (g.since_setpoint_ms <= SLV_LINK_TIMEOUT_MS) {
            g.since_setpoint_ms++;
        } else if (!g.watchdog) {
            stop_all(true); /* lost the master */
            g.watchdog = true;
            hal_led(true);
        }
        if (hal_tick_overrun()) {
            g.faults |= MN_FAULT_LOOP_OVERRUN;
        }
        hal_wdt_kick();
    }
}
