/*
 * firmware/slave/slave.c - ATmega32 slave: two wheels' RPM loops (the paper's lower layer).
 *
 * Every 1 ms tick (Timer2):
 *   1. RPM loop (marker PC0 high): encoder snapshot -> 32-bit counts -> wheel speed over a
 *      SLV_SPEED_WINDOW-tick window -> core PID (mn_pid_step) per motor -> PWM duty/DIR.
 *   2. link: feed received bytes to the protocol decoder; each valid setpoint frame updates the
 *      setpoints and is answered at once with a status frame (counts, speeds, duties, faults).
 *   3. link watchdog: no valid setpoint for SLV_LINK_TIMEOUT_MS -> brake both motors, reset the
 *      PIDs, LED on, FW_SLV_FAULT_LINK set; a new setpoint with enable = 1 resumes.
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
    uint16_t since_setpoint_ms;
    uint8_t faults; /* latched until reported */
    uint16_t rx_errors_seen;
    fw_link_rx_t rx;
} slave_t;

static slave_t g;

static void brake_all(void)
{
    for (uint8_t m = 0; m < HAL_MOTOR_COUNT; m++) {
        hal_motor_brake(m);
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
    fw_status_t st;
    for (uint8_t m = 0; m < HAL_MOTOR_COUNT; m++) {
        st.counts[m] = g.counts[m];
        st.wheel_radps[m] = g.speed_radps[m];
        st.duty[m] = g.duty[m];
    }
    uint16_t rx_err = hal_uart_rx_errors(0);
    if (rx_err != g.rx_errors_seen) {
        g.rx_errors_seen = rx_err;
        g.faults |= FW_SLV_FAULT_RX;
    }
    uint8_t therm = hal_motor_faults();
    st.faults = (uint8_t)(g.faults | (g.enabled ? 0 : FW_SLV_FAULT_LINK) |
                          ((therm & 1u) ? FW_SLV_FAULT_THERM0 : 0) | ((therm & 2u) ? FW_SLV_FAULT_THERM1 : 0));
    uint8_t frame[FW_LINK_MAX_FRAME];
    uint8_t n = fw_link_encode_status(&g.rx, &st, frame, sizeof frame);
    if (n > 0 && hal_uart_write(0, frame, n)) {
        g.faults = 0; /* latched bits reported */
    }
}

static void link_service(void)
{
    int16_t c;
    while ((c = hal_uart_getc(0)) >= 0) {
        fw_setpoint_t sp;
        fw_link_result_t r = fw_link_feed_setpoint(&g.rx, (uint8_t)c, &sp);
        if (r == FW_LINK_MSG) {
            g.since_setpoint_ms = 0;
            if (sp.enable) {
                g.setpoint_radps[0] = sp.wheel_radps[0];
                g.setpoint_radps[1] = sp.wheel_radps[1];
                g.enabled = true;
                hal_led(false);
            } else if (g.enabled) {
                brake_all();
            }
            send_status();
        } else if (r == FW_LINK_ERROR) {
            g.faults |= FW_SLV_FAULT_RX;
        }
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
    fw_link_rx_init(&g.rx);
    g.since_setpoint_ms = SLV_LINK_TIMEOUT_MS + 1u;
    brake_all();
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
        } else if (g.enabled) {
            brake_all(); /* lost the master */
            hal_led(true);
        }
        if (hal_tick_overrun()) {
            g.faults |= FW_SLV_FAULT_OVERRUN;
        }
        hal_wdt_kick();
    }
}
