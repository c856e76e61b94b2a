/*
 * firmware/master/master.c - ATmega2560 master: position loop (the paper's upper layer).
 *
 * Every 10 ms tick (Timer1), with marker PA0 high around steps 1..6 (the "position loop"):
 *   1. gyro: the ADXRS450 answer to the previous tick's command (adxrs450.c checks parity,
 *      status and fault bits; a rejected frame makes this update wheels-only), next command sent.
 *   2. wheel counts from the slaves' latest status frames (FL, FR from slave 0; RL, RR from 1).
 *   3. odometry (core mn_odomq_update, the fixed-point twin of mn_odom_update; mode selectable
 *      by the host) with the RPM setpoints and motor commands as slip evidence.
 *   4. position controller (core mn_posctlq_step, the fixed-point twin of mn_posctl_step; the
 *      odometry's pose carries its heading's cos/sin) -> four wheel setpoints in 2^-16 rad/s.
 *   5. one SLAVE_SETPOINT_Q frame to each slave (wheel speeds in 2^-8 rad/s; ENABLE when running,
 *      BRAKE when stopped or a slave is lost), encoded in place in the UART ring.
 *   6. overrun check: the next tick already due -> overrun counted and reported.
 * Then, outside the measured loop: decode the slaves' status frames and host commands (each
 * acknowledged with MASTER_ACK), and send MASTER_TELEMETRY every telemetry period (default
 * 50 ms, HOST_SET_TELEMETRY changes it), followed by MASTER_REFERENCE (the controller's reference)
 * while a path runs. Counters for tools: fw_diag (diag.h).
 * Host commands (docs/protocol.md): SET_GOAL / SET_WAYPOINTS store the path (and replace it at
 * once while running), START (odometry mode) starts it from the current pose, STOP stops.
 */
#include <stddef.h>

#include "adxrs450.h"
#include "diag.h"
#include "fwlink.h"
#include "hal/hal.h"
#include "master_config.h"
#include "master_faults.h"
#include "mecanav/fixed.h"
#include "mecanav/kinematics.h"
#include "mecanav/odometry_q.h"
#include "mecanav/posctl_q.h"

typedef struct master {
    mn_kinematics_t kin;
    mn_odomq_t odom;      /* fixed-point twins of the core's odometry and controller */
    mn_posctlq_t pc;      /* (mecanav/fixed.h: the float ones cost 30k cycles a tick here) */
    mn_odomq_report_t rep;
    mn_posctlq_output_t out;
    bool odom_ready;
    uint8_t odom_mode;
    bool traction; /* START asked for traction control: MN_SETPOINT_TRACTION to the slaves */
    /* slaves */
    fw_link_t slink[2];
    mn_msg_slave_status_t st[2];
    bool st_fresh[2];
    bool st_bytes[2];      /* some byte arrived from the slave since the last tick */
    uint8_t st_age[2];     /* ticks since its last status frame */
    uint8_t silent_age[2]; /* ticks since its last byte */
    bool slave_lost[2];
    /* the odometry's input, kept up to date where its parts arrive (status frames: counts and
     * commands; the controller: setpoints) instead of being rebuilt every tick */
    mn_odomq_input_t oin;
    /* gyro */
    uint8_t gyro_frames;
    uint8_t gyro_win_n, gyro_win_bad; /* frames / dropped ones in the current rate window */
    uint8_t gyro_cal_bad;            /* frames dropped in the current calibration window */
    bool gyro_cal_rate_failed;       /* the last calibration window had too many dropped frames */
    bool gyro_valid;
    int32_t gyro_q16radps;     /* last accepted reading minus the start-up bias, 2^-16 rad/s */
    int32_t gyro_raw_q16radps; /* last accepted reading */
    /* start-up gyro bias calibration (master_config.h) */
    bool gyro_cal_done;
    uint16_t gyro_cal_n;
    int32_t gyro_cal_sum_q16; /* sum of raw readings (fits: n <= 4,500, static assert below) */
    int32_t gyro_cal_counts[MN_WHEEL_COUNT]; /* counts when the average (re)started */
    int32_t gyro_bias_q16radps;
    /* host */
    fw_link_t host;
    mn_pose2d_t path[MN_POSCTL_MAX_WAYPOINTS];
    uint8_t path_count;
    uint8_t path_base;    /* the controller runs path[path_base..] (a resumed route: the rest) */
    bool running;
    bool paused;          /* a slave was lost while running: braked, resumed if it returns in time */
    uint8_t pause_ticks;
    uint16_t telemetry_period_ticks; /* 0 = off */
    uint16_t telemetry_div;
    uint8_t health_div;
    bool health_due; /* send MASTER_HEALTH after this command's ACK */
    uint32_t t_ms;
    uint8_t flags; /* MN_TELEM_* latched until reported */
    mn_proto_msg_t msg; /* one message buffer (the union is ~200 B) */
} master_t;

master_t g_master;
fw_diag_t fw_diag; /* read by name by the harnesses (diag.h) */
#define g g_master

/* The rejected share of the last MST_GYRO_RATE_WINDOW frames (fw_diag.gyro_bad_permille,
 * MASTER_HEALTH), updated at the end of each window. */
static void gyro_rate_count(bool bad)
{
    g.gyro_win_n++;
    g.gyro_win_bad = (uint8_t)(g.gyro_win_bad + (bad ? 1u : 0u));
    if (g.gyro_win_n >= MST_GYRO_RATE_WINDOW) {
        fw_diag.gyro_bad_permille = (uint16_t)((uint16_t)g.gyro_win_bad * (1000u / MST_GYRO_RATE_WINDOW));
        g.gyro_win_n = 0;
        g.gyro_win_bad = 0;
    }
}

static void gyro_step(void)
{
    uint32_t rx;
    if (hal_spi_poll32(&rx)) {
        if (g.gyro_frames < ADX_STARTUP_FRAMES) {
            g.gyro_frames++; /* answers to the CHK start-up sequence: not rate data */
            g.gyro_valid = false;
        } else {
            uint8_t bits;
            int16_t lsb = 0;
            adx_result_t r = adx_parse(rx, &lsb, &bits);
            if (r == ADX_OK) {
                g.gyro_raw_q16radps = adx_lsb_to_q16radps(lsb);
                g.gyro_q16radps = g.gyro_raw_q16radps - g.gyro_bias_q16radps;
                g.gyro_valid = true;
                fw_diag.gyro_bad_run = 0;
                fw_diag.gyro_ok++;
                gyro_rate_count(false);
            } else {
                gyro_rate_count(true);
                g.gyro_valid = false;
                fw_diag.gyro_rejects++;
                if (r == ADX_ERR_PARITY) {
                    fw_diag.gyro_parity++;
                }
                if (fw_diag.gyro_bad_run < UINT16_MAX) {
                    fw_diag.gyro_bad_run++;
                }
                g.flags |= MN_TELEM_GYRO_FAULT;
            }
        }
    } else {
        g.gyro_valid = false; /* no answer this tick (SPI still busy): do not reuse the old rate */
        if (g.gyro_frames >= ADX_STARTUP_FRAMES) {
            fw_diag.gyro_missing++;
            gyro_rate_count(true);
        }
    }
    (void)hal_spi_start32(adx_command(g.gyro_frames < ADX_STARTUP_FRAMES / 2u));
}

/* Configure the odometry once, at boot before the tick starts: mn_odomq_init validates the
 * configuration and builds its rows in float (~140,000 cycles, 9 ms: it used to run inside the
 * tick where the slaves first answered and again when the calibration ended, the run's longest
 * iterations). */
static bool odom_init(void)
{
    mn_odom_config_t oc;
    const mn_pose2d_t zero = {0, 0, 0};
    const int32_t counts[MN_WHEEL_COUNT] = {0, 0, 0, 0};
    (void)mn_odom_config_default(&oc);
    oc.mode = g.odom_mode;
    oc.encoder.counts_per_turn = MST_ENC_LINES;
    oc.encoder.decoding = MST_ENC_DECODING;
    oc.encoder.gear_ratio = MST_GEAR_RATIO;
    return mn_odomq_init(&g.odom, &g.kin, &oc, counts, &zero, MST_DT_S) == MN_OK;
}

/* (Re)start the odometry at pose (0, 0, 0) from these counts, in the current mode. */
static bool odom_start(const int32_t counts[MN_WHEEL_COUNT])
{
    const mn_pose2d_t zero = {0, 0, 0};
    if (!g.odom.initialised || mn_odomq_set_mode(&g.odom, (mn_odom_mode_t)g.odom_mode) != MN_OK) {
        return false;
    }
    for (uint8_t w = 0; w < MN_WHEEL_COUNT; w++) {
        g.rep.delta_counts[w] = 0; /* (hold_counts extrapolates with them) */
    }
    return mn_odomq_reset(&g.odom, counts, &zero) == MN_OK;
}

static void gyro_cal_restart(const int32_t counts[MN_WHEEL_COUNT])
{
    if (g.gyro_cal_n > 0 && fw_diag.gyro_cal_restarts < UINT16_MAX) {
        fw_diag.gyro_cal_restarts++;
    }
    g.gyro_cal_n = 0;
    g.gyro_cal_bad = 0;
    g.gyro_cal_sum_q16 = 0;
    for (uint8_t w = 0; w < MN_WHEEL_COUNT; w++) {
        g.gyro_cal_counts[w] = counts[w];
    }
}

/* Start-up gyro bias: average MST_GYRO_CAL_TICKS accepted readings while the robot stands still
 * (counts unchanged since the average started) and both slaves answer; a moving wheel or a lost
 * slave restarts it. A rejected or missing frame is dropped (counted in the window); more than
 * MST_GYRO_CAL_BAD_MAX of them restart the window and mark the gyro's rate as failed
 * (START refused with MN_START_GYRO_BAD_RATE). Runs once, from the tick the odometry starts. */
static void gyro_cal_step(const int32_t counts[MN_WHEEL_COUNT], bool slaves_ok)
{
    if (g.gyro_cal_done || !g.odom_ready || g.gyro_frames < ADX_STARTUP_FRAMES) {
        return; /* (the gyro's start-up answers are not readings: neither used nor dropped) */
    }
    bool still = true;
    for (uint8_t w = 0; w < MN_WHEEL_COUNT; w++) {
        still = still && counts[w] == g.gyro_cal_counts[w];
    }
    if (!still || !slaves_ok) {
        gyro_cal_restart(counts);
        return;
    }
    if (!g.gyro_valid) {
        if (++g.gyro_cal_bad > MST_GYRO_CAL_BAD_MAX) {
            g.gyro_cal_rate_failed = true;
            gyro_cal_restart(counts);
        }
        return;
    }
    g.gyro_cal_sum_q16 += g.gyro_raw_q16radps;
    g.gyro_cal_n++;
    if (g.gyro_cal_n >= MST_GYRO_CAL_TICKS) {
        const int32_t n = (int32_t)g.gyro_cal_n, sum = g.gyro_cal_sum_q16;
        g.gyro_bias_q16radps = (sum >= 0 ? sum + n / 2 : sum - n / 2) / n; /* rounded mean */
        g.gyro_q16radps = g.gyro_raw_q16radps - g.gyro_bias_q16radps;
        g.gyro_cal_done = true;
        g.gyro_cal_rate_failed = false;
        fw_diag.gyro_cal_samples = g.gyro_cal_n;
        fw_diag.gyro_cal_dropped = g.gyro_cal_bad;
        /* the odometry integrated the uncorrected rate while calibrating; the robot has not moved
         * (counts unchanged), so it restarts at the origin with the bias removed from now on */
        g.odom_ready = odom_start(counts);
        mn_real_t b = mn_q_to_real(g.gyro_bias_q16radps, 16) / MST_GYRO_BIAS_DIAG_LSB_RADPS;
        b = b > 32767.0f ? 32767.0f : (b < -32768.0f ? -32768.0f : b);
        fw_diag.gyro_bias = (uint16_t)(int16_t)(b < 0 ? b - 0.5f : b + 0.5f);
    }
}

/* 2^-16 rad/s -> the wire's 2^-8 rad/s, rounded half up, saturated to int16 (+-128 rad/s; the
 * controller's wheel limit is below): the shift as a byte move of the biased-free value (its low
 * 16 bits after >> 8 are the two's complement result) */
static inline int16_t q16_to_q8(int32_t v)
{
    const int32_t t = v + 128;
    if (t >= INT32_C(0x800000)) {
        return INT16_MAX;
    }
    if (t < -INT32_C(0x800000)) {
        return INT16_MIN;
    }
    return (int16_t)(uint16_t)((uint32_t)t >> 8);
}

/* One setpoint frame to slave s (wheels 2s, 2s + 1), encoded straight into the UART's transmit
 * ring (no copy); a copy through hal_uart_write only if the ring lacks the contiguous room (it is
 * drained between ticks). */
static void send_setpoint(uint8_t s, const int32_t w_q16radps[2], uint8_t flags)
{
    const mn_msg_slave_setpoint_q_t sp = {{q16_to_q8(w_q16radps[0]), q16_to_q8(w_q16radps[1])}, flags};
    const uint8_t port = s ? HAL_MST_SLAVE1_UART : HAL_MST_SLAVE0_UART;
    uint8_t *p = hal_uart_tx_claim(port, MN_PROTO_SETPOINT_Q_ENCODED);
    if (p != NULL) {
        hal_uart_tx_finish(port, fw_link_encode_setpoint_q(&g.slink[s], &sp, p, MN_PROTO_SETPOINT_Q_ENCODED));
        return;
    }
    uint8_t frame[MN_PROTO_SETPOINT_Q_ENCODED];
    const uint8_t n = fw_link_encode_setpoint_q(&g.slink[s], &sp, frame, sizeof frame);
    if (!hal_uart_write(port, frame, n)) {
        fw_diag.tx_drops++;
    }
}

static uint8_t start_block(void);
static mn_status_t resume_path(void);

/* The odometry flags a frozen encoder (and leaves its wheel out): counted for the tools. */
static void __attribute__((noinline)) frozen_seen(void)
{
    if (fw_diag.frozen_ticks < UINT16_MAX) {
        fw_diag.frozen_ticks++;
    }
    fw_diag.frozen_mask |= g.rep.frozen_mask;
}

/* No fresh status from slave s this tick (not yet lost): its wheels' counts (2 s, 2 s + 1) are
 * held, i.e. extrapolated by the last update's deltas; the real ones, when a status arrives,
 * correct the sum. Off the common path (noinline). */
static void __attribute__((noinline)) hold_counts(uint8_t s)
{
    if (!g.odom_ready || g.slave_lost[s]) {
        return;
    }
    const uint8_t w = (uint8_t)(2u * s);
    g.oin.counts[w] = g.odom.last_counts[w] + g.rep.delta_counts[w];
    g.oin.counts[w + 1] = g.odom.last_counts[w + 1] + g.rep.delta_counts[w + 1];
    fw_diag.slave_held[s]++;
    if (g.st_age[s] > fw_diag.slave_held_max[s]) {
        fw_diag.slave_held_max[s] = g.st_age[s];
    }
}

static void position_loop(void)
{
    gyro_step();

    bool slaves_ok = true;
    mn_odomq_input_t *in = &g.oin; /* counts, commands and setpoints already in place */
    for (uint8_t s = 0; s < 2; s++) {
        if (g.st_fresh[s]) {
            g.st_fresh[s] = false;
            g.st_age[s] = 0;
        } else {
            if (g.st_age[s] < 255u) {
                g.st_age[s]++;
            }
            hold_counts(s);
        }
        if (g.st_bytes[s]) {
            g.st_bytes[s] = false;
            g.silent_age[s] = 0;
        } else if (g.silent_age[s] < 255u) {
            g.silent_age[s]++;
        }
        /* lost: silent for MST_SLAVE_TIMEOUT_TICKS, or no valid status for the lossy limit */
        if (g.silent_age[s] >= MST_SLAVE_TIMEOUT_TICKS || g.st_age[s] >= MST_SLAVE_LOSSY_TIMEOUT_TICKS) {
            slaves_ok = false;
            g.flags |= MN_TELEM_SLAVE_TIMEOUT;
            if (!g.slave_lost[s]) {
                g.slave_lost[s] = true;
                fw_diag.slave_timeouts[s]++;
            }
        } else {
            g.slave_lost[s] = false;
        }
    }

    gyro_cal_step(in->counts, slaves_ok);
    in->gyro_q16radps = g.gyro_q16radps;
    in->gyro_valid = g.gyro_valid;
    in->setpoint_valid = g.running;

    if (!g.odom_ready) {
        if (g.st_age[0] == 0 && g.st_age[1] == 0) {
            g.odom_ready = odom_start(in->counts);
            gyro_cal_restart(in->counts);
            g.gyro_cal_done = MST_GYRO_CAL_TICKS == 0u;
        }
    } else {
        hal_mark(1, true);
        (void)mn_odomq_update(&g.odom, in, &g.rep);
        hal_mark(1, false);
        if (g.rep.frozen_mask) {
            frozen_seen();
        }
    }

    if (!slaves_ok && g.running) {
        /* brake both slaves; the rest of the route is kept for MST_SLAVE_RESUME_TICKS */
        g.path_base = (uint8_t)(g.path_base + g.pc.pc.index);
        (void)mn_posctlq_stop(&g.pc);
        g.running = false;
        g.paused = true;
        g.pause_ticks = 0;
        fw_diag.route_pauses++;
    } else if (g.paused) {
        if (++g.pause_ticks > MST_SLAVE_RESUME_TICKS) {
            g.paused = false; /* the link stayed down: the route is abandoned (START again) */
        } else if (slaves_ok && start_block() == MN_START_OK && resume_path() == MN_OK) {
            fw_diag.route_resumes++;
        }
    }
    bool enable = false;
    hal_mark(2, true);
    /* running implies odom_ready (start_path); the pose carries its heading's cos/sin */
    bool stepped = g.running && mn_posctlq_step(&g.pc, &g.odom.pose, &g.out) == MN_OK;
    hal_mark(2, false);
    if (stepped) {
        enable = true;
        for (uint8_t w = 0; w < MN_WHEEL_COUNT; w++) {
            in->setpoint_q16radps[w] = g.out.wheel_q16radps[w];
        }
    } else {
        for (uint8_t w = 0; w < MN_WHEEL_COUNT; w++) {
            in->setpoint_q16radps[w] = 0;
        }
    }

    /* stopped: brake (holds the robot); running: RPM loops on, but a wheel whose encoder the
     * odometry flags frozen coasts (its RPM loop would run it at full duty) */
    const uint8_t flags = (uint8_t)((enable ? MN_SETPOINT_ENABLE : MN_SETPOINT_BRAKE) |
                                    (g.traction ? MN_SETPOINT_TRACTION : 0u));
    const uint8_t fz = enable ? g.rep.frozen_mask : 0u;
    send_setpoint(0, &in->setpoint_q16radps[0], (uint8_t)(flags | ((fz & 1u) ? MN_SETPOINT_COAST_M0 : 0u) |
                                                            ((fz & 2u) ? MN_SETPOINT_COAST_M1 : 0u)));
    send_setpoint(1, &in->setpoint_q16radps[2], (uint8_t)(flags | ((fz & 4u) ? MN_SETPOINT_COAST_M0 : 0u) |
                                                            ((fz & 8u) ? MN_SETPOINT_COAST_M1 : 0u)));
}

/* What a START would be refused for now (mn_start_block_t; MN_START_OK: accepted). */
static uint8_t start_block(void)
{
    if (!g.odom_ready || g.slave_lost[0] || g.slave_lost[1]) {
        return MN_START_NO_SLAVES; /* no odometry yet (the slaves have not answered) or a slave lost */
    }
    if (g.path_count == 0) {
        return MN_START_NO_PATH;
    }
    if (fw_diag.gyro_bad_run >= MST_GYRO_DEAD_COUNT) {
        return MN_START_GYRO_DEAD;
    }
    if (!g.gyro_cal_done) {
        return g.gyro_cal_rate_failed ? MN_START_GYRO_BAD_RATE : MN_START_GYRO_CAL;
    }
    if (fw_diag.gyro_bad_permille > MST_GYRO_BAD_MAX_PERMILLE) {
        return MN_START_GYRO_BAD_RATE;
    }
    return MN_START_OK;
}

static bool send_health(void);

/* Run path[path_base..path_count) from the current pose. */
static mn_status_t run_path(void)
{
    mn_pose2d_t pose = {0, 0, 0};
    (void)mn_odomq_get_pose(&g.odom, &pose);
    g.paused = false;
    mn_status_t st = mn_posctlq_set_path(&g.pc, &pose, &g.path[g.path_base], (uint8_t)(g.path_count - g.path_base));
    if (st == MN_OK) {
        g.running = true;
    }
    return st;
}

static mn_status_t resume_path(void)
{
    return g.path_base < g.path_count ? run_path() : MN_ERR_STATE;
}

static mn_status_t start_path(void)
{
    const uint8_t block = start_block();
    if (block != MN_START_OK) {
        if (fw_diag.start_refusals < UINT16_MAX) {
            fw_diag.start_refusals++;
        }
        fw_diag.last_refusal = block;
        g.health_due = true; /* the reason follows the ACK (MASTER_HEALTH) */
        return MN_ERR_STATE;
    }
    g.path_base = 0;
    return run_path();
}

/* Apply one host command; returns the status acknowledged to the host. */
static mn_status_t host_command(const mn_proto_msg_t *m)
{
    switch (m->type) {
    case MN_MSG_HOST_SET_GOAL:
        g.path[0] = m->u.set_goal.goal;
        g.path_count = 1;
        g.paused = false; /* a new path is not resumed: START it */
        return g.running ? start_path() : MN_OK;
    case MN_MSG_HOST_SET_WAYPOINTS:
        if (m->u.waypoints.count < 1 || m->u.waypoints.count > MN_POSCTL_MAX_WAYPOINTS) {
            return MN_ERR_RANGE;
        }
        for (uint8_t i = 0; i < m->u.waypoints.count; i++) {
            g.path[i] = m->u.waypoints.wp[i];
        }
        g.path_count = m->u.waypoints.count;
        g.paused = false;
        return g.running ? start_path() : MN_OK;
    case MN_MSG_HOST_START:
        if ((m->u.start.odom_mode & MN_START_ODOM_MODE_MASK) >= MN_ODOM_MODE_COUNT) {
            return MN_ERR_RANGE;
        }
        g.odom_mode = (uint8_t)(m->u.start.odom_mode & MN_START_ODOM_MODE_MASK);
        g.traction = (m->u.start.odom_mode & MN_START_TRACTION) != 0;
        if (g.odom_ready) {
            (void)mn_odomq_set_mode(&g.odom, (mn_odom_mode_t)g.odom_mode);
        }
        return start_path();
    case MN_MSG_HOST_STOP:
        (void)mn_posctlq_stop(&g.pc);
        g.running = false;
        g.paused = false;
        return MN_OK;
    case MN_MSG_HOST_SET_LIMITS: {
        /* the controller's speed limits (default: master_config.h); validated by the core,
         * which keeps the current path and command (a change while running takes effect at once) */
        mn_posctl_config_t c = g.pc.pc.cfg;
        c.vmax_mps = m->u.limits.vmax_mps;
        c.amax_mps2 = m->u.limits.amax_mps2;
        c.omega_max_radps = m->u.limits.omega_max_radps;
        c.alpha_max_radps2 = m->u.limits.alpha_max_radps2;
        return mn_posctlq_set_config(&g.pc, &c);
    }
    case MN_MSG_HOST_SET_TELEMETRY:
        g.telemetry_period_ticks = (uint16_t)((m->u.telemetry_cfg.period_ms + 9u) / 10u);
        return MN_OK;
    default:
        return MN_ERR_STATE; /* not a host command */
    }
}

static void send_host(void)
{
    uint8_t frame[80]; /* telemetry: 76 B on the wire */
    uint8_t n = fw_link_encode(&g.host, &g.msg, frame, sizeof frame);
    if (n > 0) {
        (void)hal_uart_write(HAL_MST_HOST_UART, frame, n);
    }
}

static void service_links(void)
{
    for (uint8_t s = 0; s < 2; s++) {
        int16_t c;
        uint8_t port = s ? HAL_MST_SLAVE1_UART : HAL_MST_SLAVE0_UART;
        while ((c = hal_uart_getc(port)) >= 0) {
            mn_proto_result_t r = fw_link_push(&g.slink[s], (uint8_t)c, &g.msg);
            if (r == MN_PROTO_MSG && g.msg.type == MN_MSG_SLAVE_STATUS) {
                g.st[s] = g.msg.u.status;
                /* slave 0 drives FL, FR; slave 1 RL, RR (wheel indices 2 s, 2 s + 1) */
                g.oin.counts[2 * s] = g.msg.u.status.counts[0];
                g.oin.counts[2 * s + 1] = g.msg.u.status.counts[1];
                /* duties in Q15 as they arrive (the odometry's slip evidence) */
                g.oin.motor_cmd_q15[2 * s] = mn_q_duty_q15(g.msg.u.status.command[0]);
                g.oin.motor_cmd_q15[2 * s + 1] = mn_q_duty_q15(g.msg.u.status.command[1]);
                g.st_fresh[s] = true;
                fw_diag.slave_status[s]++;
                if (g.msg.u.status.faults & ~(MN_FAULT_WATCHDOG | MN_FAULT_SLIP)) {
                    /* watchdog = braked while stopped: normal; slip = traction control at work */
                    g.flags |= MN_TELEM_SLAVE_FAULT;
                }
            } else if (r >= MN_PROTO_ERR_COBS) {
                fw_diag.slave_rejects[s]++;
            }
            g.st_bytes[s] = true; /* the link is alive, even if this frame was rejected */
        }
    }
    int16_t c;
    while ((c = hal_uart_getc(HAL_MST_HOST_UART)) >= 0) {
        mn_proto_result_t r = fw_link_push(&g.host, (uint8_t)c, &g.msg);
        if (r == MN_PROTO_MSG) {
            uint8_t seq = g.msg.seq, type = g.msg.type;
            mn_status_t st = host_command(&g.msg);
            fw_diag.host_cmds++;
            g.msg.type = MN_MSG_MASTER_ACK;
            g.msg.u.ack.acked_seq = seq;
            g.msg.u.ack.acked_type = type;
            g.msg.u.ack.status = (uint8_t)st;
            send_host();
            if (g.health_due && send_health()) {
                g.health_due = false; /* else with the next telemetry frame */
            }
        } else if (r >= MN_PROTO_ERR_COBS) {
            fw_diag.host_rejects++;
        }
    }
}

/* MASTER_HEALTH: gyro counts and rate, START's blocking reason, slave link losses. Encoded
 * straight into the host UART's ring only when it has the room (else false: try again later; a
 * telemetry + reference pair every 10 ms leaves 27 of its 127 bytes, so then it waits for a tick
 * without a reference), so it never displaces a telemetry frame nor skips a sequence number. */
enum { MST_HEALTH_ENCODED = MN_PROTO_HEADER_LEN + 21 + MN_PROTO_CRC_LEN + 2 };
static bool send_health(void)
{
    mn_msg_health_t *h = &g.msg.u.health;
    g.msg.type = MN_MSG_MASTER_HEALTH;
    h->t_ms = g.t_ms;
    h->gyro_ok = fw_diag.gyro_ok;
    h->gyro_bad = (uint16_t)(fw_diag.gyro_rejects + fw_diag.gyro_missing);
    h->gyro_bad_permille = fw_diag.gyro_bad_permille;
    if (!g.gyro_cal_done) { /* while calibrating: the share in the current window */
        const uint16_t n = (uint16_t)(g.gyro_cal_n + g.gyro_cal_bad);
        h->gyro_bad_permille = n ? (uint16_t)((uint32_t)g.gyro_cal_bad * 1000u / n) : 0u;
    }
    h->start_block = start_block();
    h->last_refusal = (uint8_t)fw_diag.last_refusal;
    for (uint8_t s = 0; s < 2; s++) {
        h->slave_missed[s] = fw_diag.slave_held[s];
        h->slave_rejects[s] = fw_diag.slave_rejects[s];
    }
    h->frozen_mask = g.rep.frozen_mask;
    uint8_t *p = hal_uart_tx_claim(HAL_MST_HOST_UART, MST_HEALTH_ENCODED);
    if (p == NULL) {
        return false;
    }
    hal_uart_tx_finish(HAL_MST_HOST_UART, fw_link_encode(&g.host, &g.msg, p, MST_HEALTH_ENCODED));
    return true;
}

static void send_telemetry(void)
{
    mn_msg_telemetry_t *t = &g.msg.u.telemetry;
    g.msg.type = MN_MSG_MASTER_TELEMETRY;
    t->t_ms = g.t_ms;
    t->pose.x_m = t->pose.y_m = t->pose.theta_rad = 0;
    if (g.odom_ready) {
        (void)mn_odomq_get_pose(&g.odom, &t->pose);
    }
    mn_posctl_output_t fo; /* the controller's figures in float, for the host */
    const bool have_out = g.running && mn_posctlq_output_to_float(&g.pc, &g.out, &fo) == MN_OK;
    t->chassis = have_out ? fo.chassis : (mn_chassis_speeds_t){0, 0, 0};
    for (uint8_t w = 0; w < MN_WHEEL_COUNT; w++) {
        t->wheel_set_radps[w] = mn_q_to_real(g.oin.setpoint_q16radps[w], 16);
    }
    t->wheel_meas_radps[MN_WHEEL_FL] = g.st[0].speed_radps[0];
    t->wheel_meas_radps[MN_WHEEL_FR] = g.st[0].speed_radps[1];
    t->wheel_meas_radps[MN_WHEEL_RL] = g.st[1].speed_radps[0];
    t->wheel_meas_radps[MN_WHEEL_RR] = g.st[1].speed_radps[1];
    t->gyro_radps = mn_q_to_real(g.gyro_q16radps, 16);
    t->slip_mask = g.rep.slip_mask;
    t->posctl_mode = g.pc.pc.mode;
    t->target_index = g.pc.pc.index;
    t->flags = (uint8_t)(g.flags | (g.pc.pc.mode == MN_POSCTL_ARRIVED ? MN_TELEM_ARRIVED : 0) |
                         (g.gyro_cal_done ? 0 : MN_TELEM_GYRO_CAL) |
                         (fw_diag.gyro_bad_run >= MST_GYRO_DEAD_COUNT ? MN_TELEM_GYRO_FAULT : 0));
    g.flags = 0;
    send_host();
    if (g.running) { /* the controller's reference of this tick, same t_ms (docs/protocol.md) */
        mn_pose2d_t ref;
        if (mn_posctlq_reference(&g.pc, &g.out, &ref) == MN_OK) {
            g.msg.type = MN_MSG_MASTER_REFERENCE;
            g.msg.u.reference.t_ms = g.t_ms;
            g.msg.u.reference.ref = ref;
            send_host();
        }
    }
    if (g.health_div < MST_HEALTH_DIV) {
        g.health_div++;
    }
    if ((g.health_div >= MST_HEALTH_DIV || g.health_due) && send_health()) {
        g.health_div = 0;
        g.health_due = false;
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
        .k_pos_per_s = MST_K_POS_PER_S,
        .k_cross_per_s = MST_K_CROSS_PER_S,
        .k_heading_per_s = MST_K_HEADING_PER_S,
        .pos_tol_m = MST_POS_TOL_M,
        .heading_tol_rad = MST_HEADING_TOL_RAD,
        .corner_max_rad = MST_CORNER_MAX_RAD,
        .wheel_max_radps = MST_WHEEL_MAX_RADPS,
    };
    (void)mn_posctlq_init(&g.pc, &pcfg, &g.kin, MST_DT_S);
    g.odom_mode = MN_ODOM_SLIP_ID;
    (void)odom_init(); /* odom_start() then only resets it (fails, and START with it, if this did) */
    g.oin.motor_cmd_valid = true; /* the slaves always report their commands (zero until then) */
    g.st_age[0] = g.st_age[1] = 255u;
    g.slave_lost[0] = g.slave_lost[1] = true; /* not seen yet: not counted as a timeout */
    g.rep.slip_wheel = -1;
    g.telemetry_period_ticks = MST_TELEMETRY_DIV;
    fw_link_init(&g.slink[0]);
    fw_link_init(&g.slink[1]);
    fw_link_init(&g.host);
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
    (void)hal_tick_wait(); /* calibration: one whole tick with nothing else running */
    fw_diag.idle_spins_full = hal_tick_wait();
    g.t_ms = 2u * (1000u / HAL_MST_TICK_HZ); /* t_ms counts from hal_tick_start(), calibration included */
    hal_wdt_start();
    hal_irq_enable();
    uint32_t spins_sum = 0;
    uint8_t spins_n = 0;
    for (;;) {
        spins_sum += hal_tick_wait();
        if (++spins_n == HAL_MST_TICK_HZ && fw_diag.idle_spins_full) {
            uint32_t idle = spins_sum * 1000u / ((uint32_t)HAL_MST_TICK_HZ * fw_diag.idle_spins_full);
            fw_diag.load_permille = (uint16_t)(idle >= 1000u ? 0u : 1000u - idle);
            spins_sum = 0;
            spins_n = 0;
        }
        g.t_ms += 1000u / HAL_MST_TICK_HZ;
#ifdef FW_BENCH
        bench_tick();
#endif
        hal_mark(0, true);
        position_loop();
        hal_mark(0, false);
        uint16_t used = hal_tick_elapsed();
        fw_diag.loops++;
        fw_diag.loop_ticks_last = used;
        if (used > fw_diag.loop_ticks_max) {
            fw_diag.loop_ticks_max = used;
        }
        if (hal_tick_overrun()) {
            fw_diag.overruns++;
            g.flags |= MN_TELEM_LOOP_OVERRUN;
        }
        service_links();
        if (g.telemetry_period_ticks && ++g.telemetry_div >= g.telemetry_period_ticks) {
            g.telemetry_div = 0;
            send_telemetry();
        }
        hal_led(g.flags != 0);
        hal_wdt_kick();
    }
}
