/*
 * firmware/master/master.c - ATmega2560 master: position loop (the paper's upper layer).
 *
 * Every 10 ms tick (Timer1), with marker PA0 high around steps 1..6 (the "position loop"):
 *   1. gyro: the ADXRS450 answer to the previous tick's command (adxrs450.c checks parity,
 *      status and fault bits; a rejected frame makes this update wheels-only), next command sent.
 *   2. wheel counts from the slaves' latest status frames (FL, FR from slave 0; RL, RR from 1).
 *   3. odometry (core mn_odom_update, mode selectable by the host) with the RPM setpoints and
 *      motor commands as slip evidence.
 *   4. position controller (core mn_posctl_step) -> four wheel setpoints in rad/s.
 *   5. one setpoint frame to each slave (enable = 0 when stopped or a slave is lost).
 *   6. overrun check: the next tick already due -> overrun counted and reported.
 * Then, outside the measured loop: decode the slaves' status frames and host commands, and send
 * telemetry every MST_TELEMETRY_DIV ticks.
 */
#include <stddef.h>

#include "adxrs450.h"
#include "fwlink.h"
#include "hal/hal.h"
#include "master_config.h"
#include "mecanav/kinematics.h"
#include "mecanav/odometry.h"
#include "mecanav/posctl.h"

typedef struct master {
    mn_kinematics_t kin;
    mn_odometry_t odom;
    mn_posctl_t pc;
    mn_odom_report_t rep;
    mn_posctl_output_t out;
    bool odom_ready;
    uint8_t odom_mode;
    /* slaves */
    fw_link_rx_t slink[2];
    fw_status_t st[2];
    bool st_fresh[2];
    uint8_t st_age[2];
    uint8_t slave_faults;
    mn_real_t wheel_sp[MN_WHEEL_COUNT];
    /* gyro */
    uint8_t gyro_frames;
    uint8_t gyro_bad_run;
    bool gyro_valid;
    mn_real_t gyro_radps;
    uint16_t gyro_rejects;
    uint16_t gyro_parity_errors;
    /* host */
    fw_host_link_t host;
    mn_pose2d_t path[MN_POSCTL_MAX_WAYPOINTS];
    uint8_t path_count;
    bool running;
    uint8_t telemetry_div;
    /* timing */
    uint16_t overruns;
    uint16_t loop_ticks_max;
    uint16_t faults; /* latched until reported */
} master_t;

master_t g_master; /* not static: the simavr harness reads counters from it by symbol */
#define g g_master

static void gyro_step(void)
{
    uint32_t rx;
    if (hal_spi_poll32(&rx)) {
        if (g.gyro_frames < ADX_STARTUP_FRAMES) {
            g.gyro_frames++; /* answers to the CHK start-up sequence: not rate data */
            g.gyro_valid = false;
        } else {
            uint8_t bits;
            mn_real_t rate = 0;
            adx_result_t r = adx_parse(rx, &rate, &bits);
            if (r == ADX_OK) {
                g.gyro_radps = rate;
                g.gyro_valid = true;
                g.gyro_bad_run = 0;
            } else {
                g.gyro_valid = false;
                g.gyro_rejects++;
                if (r == ADX_ERR_PARITY) {
                    g.gyro_parity_errors++;
                }
                if (g.gyro_bad_run < 255u) {
                    g.gyro_bad_run++;
                }
                g.faults |= FW_MST_FAULT_GYRO;
            }
        }
    } else {
        g.gyro_valid = false; /* no answer this tick (SPI still busy): do not reuse the old rate */
    }
    (void)hal_spi_start32(adx_command(g.gyro_frames < ADX_STARTUP_FRAMES / 2u));
}

static void position_loop(void)
{
    gyro_step();

    bool slaves_ok = true;
    for (uint8_t s = 0; s < 2; s++) {
        if (g.st_fresh[s]) {
            g.st_fresh[s] = false;
            g.st_age[s] = 0;
        } else if (g.st_age[s] < 255u) {
            g.st_age[s]++;
        }
        if (g.st_age[s] > MST_SLAVE_TIMEOUT_TICKS) {
            slaves_ok = false;
            g.faults |= (uint16_t)(s ? FW_MST_FAULT_SLAVE1 : FW_MST_FAULT_SLAVE0);
        }
    }

    mn_odom_input_t in;
    in.counts[MN_WHEEL_FL] = g.st[0].counts[0];
    in.counts[MN_WHEEL_FR] = g.st[0].counts[1];
    in.counts[MN_WHEEL_RL] = g.st[1].counts[0];
    in.counts[MN_WHEEL_RR] = g.st[1].counts[1];
    in.gyro_rate_radps = g.gyro_radps;
    in.gyro_valid = g.gyro_valid;
    for (uint8_t w = 0; w < MN_WHEEL_COUNT; w++) {
        in.setpoint_radps[w] = g.wheel_sp[w];
    }
    in.motor_cmd[MN_WHEEL_FL] = g.st[0].duty[0];
    in.motor_cmd[MN_WHEEL_FR] = g.st[0].duty[1];
    in.motor_cmd[MN_WHEEL_RL] = g.st[1].duty[0];
    in.motor_cmd[MN_WHEEL_RR] = g.st[1].duty[1];
    in.setpoint_valid = g.running;
    in.motor_cmd_valid = true;

    if (!g.odom_ready) {
        if (g.st_age[0] == 0 && g.st_age[1] == 0) {
            mn_odom_config_t oc;
            mn_pose2d_t zero = {0, 0, 0};
            (void)mn_odom_config_default(&oc);
            oc.mode = g.odom_mode;
            oc.encoder.counts_per_turn = MST_ENC_LINES;
            oc.encoder.decoding = MST_ENC_DECODING;
            oc.encoder.gear_ratio = MST_GEAR_RATIO;
            g.odom_ready = mn_odom_init(&g.odom, &g.kin, &oc, in.counts, &zero) == MN_OK;
        }
    } else {
        hal_mark(1, true);
        (void)mn_odom_update(&g.odom, &in, MST_DT_S, &g.rep);
        hal_mark(1, false);
    }

    if (!slaves_ok && g.running) {
        (void)mn_posctl_stop(&g.pc);
        g.running = false;
    }
    mn_pose2d_t pose = {0, 0, 0};
    if (g.odom_ready) {
        (void)mn_odom_get_pose(&g.odom, &pose);
    }
    bool enable = false;
    hal_mark(2, true);
    bool stepped = g.running && mn_posctl_step(&g.pc, &pose, MST_DT_S, &g.out) == MN_OK;
    hal_mark(2, false);
    if (stepped) {
        enable = true;
        for (uint8_t w = 0; w < MN_WHEEL_COUNT; w++) {
            g.wheel_sp[w] = g.out.wheels.w_radps[w];
        }
    } else {
        for (uint8_t w = 0; w < MN_WHEEL_COUNT; w++) {
            g.wheel_sp[w] = 0;
        }
    }

    for (uint8_t s = 0; s < 2; s++) {
        fw_setpoint_t sp;
        sp.wheel_radps[0] = g.wheel_sp[2 * s];
        sp.wheel_radps[1] = g.wheel_sp[2 * s + 1];
        sp.enable = enable;
        uint8_t frame[FW_LINK_MAX_FRAME];
        uint8_t n = fw_link_encode_setpoint(&g.slink[s], &sp, frame, sizeof frame);
        (void)hal_uart_write(s ? HAL_MST_SLAVE1_UART : HAL_MST_SLAVE0_UART, frame, n);
    }
}

static void start_path(void)
{
    mn_pose2d_t pose = {0, 0, 0};
    if (g.odom_ready) {
        (void)mn_odom_get_pose(&g.odom, &pose);
    }
    if (g.path_count > 0 && mn_posctl_set_path(&g.pc, &pose, g.path, g.path_count) == MN_OK) {
        g.running = true;
    }
}

static void host_command(const fw_host_cmd_t *c)
{
    mn_pose2d_t p = {c->x_m, c->y_m, c->theta_rad};
    switch (c->kind) {
    case FW_HOST_GOAL:
        g.path[0] = p;
        g.path_count = 1;
        start_path();
        break;
    case FW_HOST_WAYPOINT:
        if (c->index < MN_POSCTL_MAX_WAYPOINTS && c->count >= 1 && c->count <= MN_POSCTL_MAX_WAYPOINTS) {
            g.path[c->index] = p;
            if (c->index + 1u == c->count) {
                g.path_count = c->count;
                start_path();
            }
        }
        break;
    case FW_HOST_START:
        start_path();
        break;
    case FW_HOST_STOP:
        (void)mn_posctl_stop(&g.pc);
        g.running = false;
        break;
    case FW_HOST_ODOM_MODE:
        if (c->index < MN_ODOM_MODE_COUNT) {
            g.odom_mode = c->index;
            if (g.odom_ready) {
                (void)mn_odom_set_mode(&g.odom, (mn_odom_mode_t)c->index);
            }
        }
        break;
    default:
        break;
    }
}

static void service_links(void)
{
    for (uint8_t s = 0; s < 2; s++) {
        int16_t c;
        uint8_t port = s ? HAL_MST_SLAVE1_UART : HAL_MST_SLAVE0_UART;
        while ((c = hal_uart_getc(port)) >= 0) {
            fw_status_t st;
            if (fw_link_feed_status(&g.slink[s], (uint8_t)c, &st) == FW_LINK_MSG) {
                g.st[s] = st;
                g.st_fresh[s] = true;
                if (st.faults) {
                    g.faults |= FW_MST_FAULT_SLAVE_HW;
                }
            }
        }
    }
    int16_t c;
    while ((c = hal_uart_getc(HAL_MST_HOST_UART)) >= 0) {
        fw_host_cmd_t cmd;
        if (fw_link_feed_host_cmd(&g.host, (uint8_t)c, &cmd) == FW_LINK_MSG) {
            host_command(&cmd);
        }
    }
}

static void send_telemetry(void)
{
    fw_telemetry_t t;
    mn_pose2d_t pose = {0, 0, 0};
    if (g.odom_ready) {
        (void)mn_odom_get_pose(&g.odom, &pose);
    }
    t.x_m = pose.x_m;
    t.y_m = pose.y_m;
    t.theta_rad = pose.theta_rad;
    t.vx_mps = g.rep.chassis.vx_mps;
    t.vy_mps = g.rep.chassis.vy_mps;
    t.omega_radps = g.rep.chassis.omega_radps;
    t.gyro_radps = g.gyro_radps;
    for (uint8_t w = 0; w < MN_WHEEL_COUNT; w++) {
        t.wheel_sp_radps[w] = g.wheel_sp[w];
    }
    t.wheel_radps[0] = g.st[0].wheel_radps[0];
    t.wheel_radps[1] = g.st[0].wheel_radps[1];
    t.wheel_radps[2] = g.st[1].wheel_radps[0];
    t.wheel_radps[3] = g.st[1].wheel_radps[1];
    t.faults = (uint16_t)(g.faults | (g.gyro_bad_run >= MST_GYRO_DEAD_COUNT ? FW_MST_FAULT_GYRO_DEAD : 0));
    t.overruns = g.overruns;
    /* timer counts of 4 us (prescaler 64 at 16 MHz) */
    t.loop_us_max = (uint16_t)(g.loop_ticks_max * 4u);
    t.gyro_rejects = g.gyro_rejects;
    t.odom_mode = g.odom_mode;
    t.posctl_mode = g.pc.mode;
    t.slip_wheel = g.rep.slip_wheel;
    t.target_index = g.pc.index;
    uint8_t frame[FW_HOST_MAX_FRAME];
    uint8_t n = fw_link_encode_telemetry(&g.host, &t, frame, sizeof frame);
    if (n > 0 && hal_uart_write(HAL_MST_HOST_UART, frame, n)) {
        g.faults = 0;
        g.loop_ticks_max = 0;
    }
}

static void master_init(void)
{
    (void)mn_kin_init_mecanum(&g.kin, MST_LX_M, MST_LY_M, MST_WHEEL_RADIUS_M);
    mn_posctl_config_t pcfg = {
        .vmax_mps = MST_VMAX_MPS,
        .amax_mps2 = MST_AMAX_MPS2,
        .omega_max_radps = MST_OMEGA_MAX_RADPS,
        .alpha_max_radps2 = MST_ALPHA_MAX_RADPS2,
        .k_pos_per_s = 2.0f,
        .k_cross_per_s = 2.0f,
        .k_heading_per_s = 2.0f,
        .pos_tol_m = 0.01f,
        .heading_tol_rad = 0.02f,
        .corner_max_rad = 0.35f,
        .wheel_max_radps = MST_WHEEL_MAX_RADPS,
    };
    (void)mn_posctl_init(&g.pc, &pcfg, &g.kin);
    g.odom_mode = MN_ODOM_SLIP_ID;
    g.st_age[0] = g.st_age[1] = 255u;
    g.rep.slip_wheel = -1;
    fw_link_rx_init(&g.slink[0]);
    fw_link_rx_init(&g.slink[1]);
    fw_host_init(&g.host);
}

#ifdef FW_BENCH
#include "bench.h"
#endif

int main(void)
{
    hal_init();
    master_init();
    hal_uart_init(HAL_MST_HOST_UART, HAL_MST_HOST_BAUD);
    hal_uart_init(HAL_MST_SLAVE0_UART, HAL_MST_SLAVE_BAUD);
    hal_uart_init(HAL_MST_SLAVE1_UART, HAL_MST_SLAVE_BAUD);
    hal_tick_start();
    hal_wdt_start();
    hal_irq_enable();
    for (;;) {
        hal_tick_wait();
#ifdef FW_BENCH
        bench_tick();
#endif
        hal_mark(0, true);
        position_loop();
        hal_mark(0, false);
        uint16_t used = hal_tick_elapsed();
        if (used > g.loop_ticks_max) {
            g.loop_ticks_max = used;
        }
        if (hal_tick_overrun()) {
            g.overruns++;
            g.faults |= FW_MST_FAULT_OVERRUN;
        }
        service_links();
        if (++g.telemetry_div >= MST_TELEMETRY_DIV) {
            g.telemetry_div = 0;
            send_telemetry();
        }
        hal_led(g.faults != 0);
        hal_wdt_kick();
    }
}
