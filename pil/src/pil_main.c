/*
 * pil_main.c - mecanav-pil: the real firmware ELF files on simulated chips (one ATmega2560
 * master, two ATmega32 slaves, libsimavr) closing the loop through the physics plant.
 *
 *   mecanav-pil CONFIG [key=value ...]
 *
 * Time: the three chips run in lockstep, each advanced to the same cycle in quanta of
 * quantum_cycles (default 160 = 10 us), overshooting it by at most batch_cycles (32; see run()).
 * The plant is stepped from a cycle timer on the master every plant_dt_s: at cycle c it samples
 * the four LMD18200 inputs, advances over [c, c + dt] with them held (zero-order hold, as the
 * motor's electrical filter sees a PWM period of 50 us), queues the encoder edges of that interval
 * on the slaves' pins at their cycles, and updates the gyro part. Wiring: hal/include/hal/pins.h.
 * Outputs: truth CSV, host log (master USART0 bytes), summary JSON (docs/pil.md lists the fields).
 */
#define _DEFAULT_SOURCE
#include <errno.h>
#include <signal.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>
#ifdef __linux__
#include <sys/prctl.h>
#endif

#include "sim_avr.h"
#include "sim_io.h"
#include "avr_ioport.h"

#include "hal/pins.h"
#include "mecanav/plant.h"

#include "pil_adxl355.h"
#include "pil_adxrs450.h"
#include "pil_chip.h"
#include "pil_config.h"
#include "pil_encoder.h"
#include "pil_host.h"
#include "pil_lmd18200.h"
#include "pil_marker.h"
#include "pil_pins.h"
#include "pil_uart_link.h"

enum { CHIP_MASTER = 0, CHIP_SLAVE0 = 1, CHIP_SLAVE1 = 2, CHIP_COUNT = 3 };
static const char *chip_names[CHIP_COUNT] = { "master", "slave0", "slave1" };

typedef struct pil_brake_watch {
    double fault_t_s;        /* < 0: no fault yet */
    double brake_t_s;        /* first sample after the fault with both motors braked (BRAKE=1) */
    double stop_t_s;         /* first sample after the fault with both motors not driven */
} pil_brake_watch_t;

typedef struct pil_sim {
    pil_config_t cfg;
    avr_t *chip[CHIP_COUNT];
    int running[CHIP_COUNT];
    mnp_plant_t plant;
    mnp_inputs_t inputs;
    pil_lmd18200_t drv[2];
    pil_encoder_t enc[4];
    pil_adxrs450_t gyro;
    pil_adxl355_t accel; /* on the bus when the robot's [accel] enabled = 1 */
    int accel_on;
    pil_uart_link_t link[2];
    pil_host_t host;
    int host_on;
    pil_marker_t mark_master, mark_slave[2];
    avr_cycle_count_t plant_dt_cycles;
    uint64_t plant_steps, plant_edges_dropped, plant_errors;
    double next_truth_t_s;
    FILE *truth;
    pil_brake_watch_t watch[2];
    int faults_applied[4];
    double last_duty[4];
    int last_brake[4];
} pil_sim_t;

static double now_wall_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static volatile sig_atomic_t g_stop; /* SIGTERM / SIGINT: finish the run cleanly (files flushed) */

static void on_signal(int sig)
{
    (void)sig;
    g_stop = 1;
}

/* The harness dies with the process that started it (mecanav pil): the kernel sends SIGTERM when
 * that process ends, however it ends (PR_SET_PDEATHSIG), and the run loop stops as well when its
 * parent changes (the parent died before the prctl, or another kernel). */
static pid_t g_parent;

static int die_with_parent(void)
{
    g_parent = getppid();
#ifdef __linux__
    if (prctl(PR_SET_PDEATHSIG, SIGTERM) != 0) {
        fprintf(stderr, "mecanav-pil: prctl(PR_SET_PDEATHSIG) failed: %s\n", strerror(errno));
    }
#endif
    /* MECANAV_PIL_PARENT_PID (set by mecanav pil): gone already before the prctl took effect */
    const char *want = getenv("MECANAV_PIL_PARENT_PID");
    if (want != NULL && atol(want) != (long)g_parent) {
        fprintf(stderr, "mecanav-pil: parent %s is gone, not starting\n", want);
        return -1;
    }
    return 0;
}

static pil_pin_t pin(char port, int bit)
{
    pil_pin_t p = { port, (uint8_t)bit };
    return p;
}

static double sim_t_s(const pil_sim_t *s)
{
    return (double)s->chip[CHIP_MASTER]->cycle / (double)HAL_F_CPU_HZ;
}

static void apply_faults(pil_sim_t *s, double t)
{
    const pil_config_t *c = &s->cfg;
    if (!s->faults_applied[0] && c->silence_slave >= 0 && c->silence_t_s >= 0 && t >= c->silence_t_s) {
        s->faults_applied[0] = 1;
        pil_uart_link_t *l = &s->link[c->silence_slave];
        if (c->silence_dir == 0 || c->silence_dir == 2) l->dir[0].silenced = 1; /* master -> slave */
        if (c->silence_dir == 0 || c->silence_dir == 1) l->dir[1].silenced = 1; /* slave -> master */
        /* watch both slaves: the silenced one should brake by its own watchdog, the other one
         * should be stopped by the master once it notices the lost slave */
        s->watch[0].fault_t_s = t;
        s->watch[1].fault_t_s = t;
    }
    if (!s->faults_applied[1] && c->corrupt_link >= 0 && c->corrupt_t_s >= 0 && t >= c->corrupt_t_s) {
        s->faults_applied[1] = 1;
        if (c->corrupt_link <= 1) {
            s->link[c->corrupt_link].dir[0].corrupt_rate = c->corrupt_rate;
            s->link[c->corrupt_link].dir[1].corrupt_rate = c->corrupt_rate;
        } else {
            s->host.corrupt_rate = c->corrupt_rate;
            s->host.rng ^= c->seed;
        }
    }
    if (!s->faults_applied[2] && c->freeze_wheel >= 0 && c->freeze_t_s >= 0 && t >= c->freeze_t_s) {
        s->faults_applied[2] = 1;
        pil_encoder_freeze(&s->enc[c->freeze_wheel], 1);
    }
    if (!s->faults_applied[3] && c->gyro_drop_t_s >= 0 && t >= c->gyro_drop_t_s) {
        s->faults_applied[3] = 1;
        s->gyro.dropped = 1;
    }
}

static void write_truth(pil_sim_t *s, double t)
{
    if (s->truth == NULL) return;
    const mnp_plant_t *p = &s->plant;
    fprintf(s->truth, "%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f", t, p->pose.x_m, p->pose.y_m, p->pose.theta_rad,
            p->body_vx_mps, p->body_vy_mps, p->omega_radps);
    for (int w = 0; w < 4; w++) fprintf(s->truth, ",%.5f", p->wheel_speed_radps[w]);
    for (int w = 0; w < 4; w++) fprintf(s->truth, ",%.5f", p->slip_mps[w]);
    for (int w = 0; w < 4; w++) fprintf(s->truth, ",%.4f", p->motor_current_a[w]);
    for (int w = 0; w < 4; w++) {
        const mnp_motor_input_t *m = &s->inputs.motor[w];
        double signed_duty = m->brake ? 0.0 : (m->dir ? m->pwm_duty : -m->pwm_duty);
        fprintf(s->truth, ",%.4f", signed_duty);
    }
    for (int w = 0; w < 4; w++) fprintf(s->truth, ",%d", s->inputs.motor[w].brake);
    for (int w = 0; w < 4; w++) fprintf(s->truth, ",%lld", (long long)p->enc[w].count);
    fprintf(s->truth, ",%d,%.6f\n", p->gyro_rate_lsb, p->gyro_rate_radps);
}

static avr_cycle_count_t plant_timer(avr_t *avr, avr_cycle_count_t when, void *param)
{
    pil_sim_t *s = param;
    double t = (double)when / (double)HAL_F_CPU_HZ;
    double dt = (double)s->plant_dt_cycles / (double)HAL_F_CPU_HZ;
    (void)avr;
    apply_faults(s, t);
    for (int sl = 0; sl < 2; sl++) {
        pil_motor_in_t in[2];
        pil_lmd18200_sample(&s->drv[sl], in);
        for (int m = 0; m < 2; m++) {
            mnp_motor_input_t *mi = &s->inputs.motor[2 * sl + m];
            mi->pwm_duty = in[m].duty;
            mi->dir = (uint8_t)(in[m].dir ? 1 : 0);
            mi->brake = (uint8_t)(in[m].brake ? 1 : 0);
        }
        pil_brake_watch_t *bw = &s->watch[sl];
        if (bw->fault_t_s >= 0) {
            const mnp_motor_input_t *m0 = &s->inputs.motor[2 * sl], *m1 = &s->inputs.motor[2 * sl + 1];
            if (bw->brake_t_s < 0 && m0->brake && m1->brake) bw->brake_t_s = t;
            int idle0 = m0->brake || m0->pwm_duty <= 0.0, idle1 = m1->brake || m1->pwm_duty <= 0.0;
            if (bw->stop_t_s < 0 && idle0 && idle1) bw->stop_t_s = t;
        }
    }
    s->inputs.battery_v = s->cfg.battery_v;
    for (int l = 0; l < 2; l++) {
        pil_uart_link_fix_timing(&s->link[l]);
    }
    pil_uart_fix_timing(s->chip[CHIP_MASTER], s->host.uart);
    if (mnp_step(&s->plant, &s->inputs, dt) != MN_OK) {
        s->plant_errors++;
    }
    s->plant_steps++;
    for (int w = 0; w < 4; w++) {
        const mnp_encoder_t *e = &s->plant.enc[w];
        s->plant_edges_dropped += e->edges_dropped;
        for (uint32_t k = 0; k < e->edge_count; k++) {
            avr_cycle_count_t at = when + (avr_cycle_count_t)llround(e->edge[k].t_s * (double)HAL_F_CPU_HZ);
            pil_encoder_push(&s->enc[w], at, e->edge[k].a, e->edge[k].b);
        }
    }
    pil_adxrs450_set_rate(&s->gyro, s->plant.gyro_rate_lsb);
    if (s->accel_on) {
        pil_adxl355_set_accel(&s->accel, s->plant.accel_mps2[0], s->plant.accel_mps2[1]);
    }
    if (t + dt >= s->next_truth_t_s - 1e-9) {
        write_truth(s, t + dt);
        s->next_truth_t_s += s->cfg.truth_period_s;
    }
    return when + s->plant_dt_cycles;
}

static int read_blob(const char *path, void *dst, size_t size, const char *what)
{
    FILE *f = fopen(path, "rb");
    if (f == NULL) {
        fprintf(stderr, "mecanav-pil: cannot open %s: %s\n", path, strerror(errno));
        return -1;
    }
    size_t n = fread(dst, 1, size, f);
    int extra = fgetc(f);
    fclose(f);
    if (n != size || extra != EOF) {
        fprintf(stderr, "mecanav-pil: %s in %s has the wrong size (expected %zu bytes: rebuild the "
                        "Python extension and mecanav-pil from the same headers)\n", what, path, size);
        return -1;
    }
    return 0;
}

static int setup(pil_sim_t *s)
{
    pil_config_t *c = &s->cfg;
    if (c->master_elf[0] == '\0' || c->slave_elf[0][0] == '\0') {
        fprintf(stderr, "mecanav-pil: master.elf and slave0.elf are required\n");
        return -1;
    }
    if (c->slave_elf[1][0] == '\0') strcpy(c->slave_elf[1], c->slave_elf[0]);
    s->chip[CHIP_MASTER] = pil_chip_load("mecanav-pil", c->master_elf, "atmega2560", (uint32_t)HAL_F_CPU_HZ);
    s->chip[CHIP_SLAVE0] = pil_chip_load("mecanav-pil", c->slave_elf[0], "atmega32", (uint32_t)HAL_F_CPU_HZ);
    s->chip[CHIP_SLAVE1] = pil_chip_load("mecanav-pil", c->slave_elf[1], "atmega32", (uint32_t)HAL_F_CPU_HZ);
    for (int i = 0; i < CHIP_COUNT; i++) {
        if (s->chip[i] == NULL) return -1;
        s->chip[i]->run_cycle_limit = c->batch_cycles;
        s->running[i] = 1;
    }
    /* plant */
    mnp_params_t params;
    mnp_floor_t floor;
    mnp_params_default(&params);
    if (c->plant_params[0] && read_blob(c->plant_params, &params, sizeof params, "mnp_params_t") != 0) return -1;
    const mnp_floor_t *floor_p = NULL;
    if (c->plant_floor[0]) {
        if (read_blob(c->plant_floor, &floor, sizeof floor, "mnp_floor_t") != 0) return -1;
        floor_p = &floor;
    }
    mnp_pose_t pose = { c->pose_x_m, c->pose_y_m, c->pose_theta_rad };
    mn_status_t st = mnp_init(&s->plant, &params, floor_p, c->seed, &pose);
    if (st != MN_OK) {
        fprintf(stderr, "mecanav-pil: plant parameters rejected (status %d)\n", (int)st);
        return -1;
    }
    mnp_inputs_idle(&s->inputs, c->battery_v);
    /* slaves: drivers, encoders, marker */
    for (int sl = 0; sl < 2; sl++) {
        avr_t *a = s->chip[CHIP_SLAVE0 + sl];
        pil_motor_pins_t mp[2] = {
            { pin(HAL_SLV_M0_DIR_PORT, HAL_SLV_M0_DIR_BIT), pin(HAL_SLV_M0_BRAKE_PORT, HAL_SLV_M0_BRAKE_BIT), 1 },
            { pin(HAL_SLV_M1_DIR_PORT, HAL_SLV_M1_DIR_BIT), pin(HAL_SLV_M1_BRAKE_PORT, HAL_SLV_M1_BRAKE_BIT), 1 },
        };
        if (pil_lmd18200_init(a, &s->drv[sl], mp) != 0) return -1;
        const mnp_encoder_t *e0 = &s->plant.enc[2 * sl], *e1 = &s->plant.enc[2 * sl + 1];
        if (pil_encoder_init(a, &s->enc[2 * sl], pin(HAL_SLV_ENC0_A_PORT, HAL_SLV_ENC0_A_BIT),
                             pin(HAL_SLV_ENC0_B_PORT, HAL_SLV_ENC0_B_BIT), e0->a, e0->b) != 0) return -1;
        if (pil_encoder_init(a, &s->enc[2 * sl + 1], pin(HAL_SLV_ENC1_A_PORT, HAL_SLV_ENC1_A_BIT),
                             pin(HAL_SLV_ENC1_B_PORT, HAL_SLV_ENC1_B_BIT), e1->a, e1->b) != 0) return -1;
        pil_marker_init(a, &s->mark_slave[sl], pin(HAL_SLV_MARK_PORT, HAL_SLV_MARK_RPM_BIT), HAL_SLV_TICK_HZ);
        /* links: master USART1 <-> slave 0, USART2 <-> slave 1 */
        char mu = (char)('0' + (sl == 0 ? HAL_MST_SLAVE0_UART : HAL_MST_SLAVE1_UART));
        if (pil_uart_link_init(&s->link[sl], sl == 0 ? "slave0" : "slave1", s->chip[CHIP_MASTER], mu, a,
                               (char)('0' + HAL_SLV_UART), c->seed + 17u * (uint64_t)(sl + 1)) != 0) {
            fprintf(stderr, "mecanav-pil: cannot wire the UART link to %s\n", chip_names[1 + sl]);
            return -1;
        }
        s->watch[sl].fault_t_s = s->watch[sl].brake_t_s = s->watch[sl].stop_t_s = -1.0;
    }
    /* master: gyro, host link, marker */
    avr_t *m = s->chip[CHIP_MASTER];
    if (pil_adxrs450_init(m, &s->gyro, pin(HAL_MST_GYRO_CS_PORT, HAL_MST_GYRO_CS_BIT)) != 0) return -1;
    s->gyro.bad_parity_every = c->gyro_bad_parity_every;
    if (s->plant.params.accel_enabled) {
        if (pil_adxl355_init(m, &s->accel, pin(HAL_MST_ACCEL_CS_PORT, HAL_MST_ACCEL_CS_BIT)) != 0) return -1;
        s->accel_on = 1;
    }
    pil_marker_init(m, &s->mark_master, pin(HAL_MST_MARK_PORT, HAL_MST_MARK_LOOP_BIT), HAL_MST_TICK_HZ);
    s->host_on = 1;
    if (pil_host_init(&s->host, m, (char)('0' + HAL_MST_HOST_UART), c->host == PIL_HOST_PTY,
                      c->host == PIL_HOST_SCRIPT ? c->host_script : NULL, c->host_log) != 0) return -1;
    if (c->host == PIL_HOST_PTY) {
        printf("mecanav-pil: host link on %s\n", s->host.pty_path);
        fflush(stdout);
        if (c->pty_path_file[0]) {
            /* written whole or not at all: a reader polling for the file never sees it empty */
            char tmp[sizeof c->pty_path_file + 8];
            snprintf(tmp, sizeof tmp, "%s.part", c->pty_path_file);
            FILE *f = fopen(tmp, "w");
            if (f) {
                int ok = fprintf(f, "%s\n", s->host.pty_path) > 0;
                ok = (fclose(f) == 0) && ok;
                if (!ok || rename(tmp, c->pty_path_file) != 0) {
                    fprintf(stderr, "mecanav-pil: cannot write %s\n", c->pty_path_file);
                    remove(tmp);
                }
            }
        }
    }
    /* plant clock */
    s->plant_dt_cycles = (avr_cycle_count_t)llround(c->plant_dt_s * (double)HAL_F_CPU_HZ);
    if (s->plant_dt_cycles < 16) {
        fprintf(stderr, "mecanav-pil: plant_dt_s too small\n");
        return -1;
    }
    avr_cycle_timer_register(m, 1, plant_timer, s);
    if (c->truth_csv[0]) {
        s->truth = fopen(c->truth_csv, "w");
        if (s->truth == NULL) {
            fprintf(stderr, "mecanav-pil: cannot write %s\n", c->truth_csv);
            return -1;
        }
        fprintf(s->truth, "t_s,x_m,y_m,theta_rad,vx_mps,vy_mps,omega_radps,"
                          "w_fl_radps,w_fr_radps,w_rl_radps,w_rr_radps,"
                          "slip_fl_mps,slip_fr_mps,slip_rl_mps,slip_rr_mps,"
                          "i_fl_a,i_fr_a,i_rl_a,i_rr_a,duty_fl,duty_fr,duty_rl,duty_rr,"
                          "brake_fl,brake_fr,brake_rl,brake_rr,count_fl,count_fr,count_rl,count_rr,"
                          "gyro_lsb,gyro_radps\n");
    }
    return 0;
}

static const char *state_name(int st)
{
    switch (st) {
    case cpu_Running: return "running";
    case cpu_Sleeping: return "sleeping";
    case cpu_Done: return "done";
    case cpu_Crashed: return "crashed";
    case cpu_Stopped: return "stopped";
    default: return "other";
    }
}

static void json_marker(FILE *f, const char *name, const pil_marker_t *m, avr_cycle_count_t now, int last)
{
    fprintf(f, "    \"%s\": {\"iterations\": %llu, \"load_pct\": %.3f, \"min_cycles\": %llu, \"max_cycles\": %llu, "
               "\"mean_cycles\": %.1f, \"max_gap_cycles\": %llu, \"overruns\": %llu, \"missed_ticks\": %llu, "
               "\"period_cycles\": %llu, \"first_start_s\": %.9f}%s\n",
            name, (unsigned long long)m->iterations, pil_marker_load_pct(m, now), (unsigned long long)m->min_cycles,
            (unsigned long long)m->max_cycles,
            m->iterations ? (double)m->busy_cycles / (double)m->iterations : 0.0,
            (unsigned long long)m->max_gap_cycles, (unsigned long long)m->overruns,
            (unsigned long long)m->missed_ticks, (unsigned long long)m->period_cycles,
            m->iterations ? (double)m->first_rise / (double)HAL_F_CPU_HZ : -1.0, last ? "" : ",");
}

static void json_num(FILE *f, const char *k, double v, const char *sep)
{
    if (v < 0 || !isfinite(v)) fprintf(f, "\"%s\": null%s", k, sep);
    else fprintf(f, "\"%s\": %.6f%s", k, v, sep);
}

static void write_summary(pil_sim_t *s, double wall_s)
{
    FILE *f = s->cfg.summary_json[0] ? fopen(s->cfg.summary_json, "w") : NULL;
    double t = sim_t_s(s);
    double rtf = wall_s > 0 ? t / wall_s : 0.0;
    printf("mecanav-pil: simulated %.3f s in %.3f s wall: sim_realtime_factor %.2f\n", t, wall_s, rtf);
    if (f == NULL) return;
    avr_cycle_count_t now = s->chip[CHIP_MASTER]->cycle;
    const mnp_plant_t *p = &s->plant;
    double cpu_s = (double)clock() / (double)CLOCKS_PER_SEC;
    fprintf(f, "{\n  \"sim_time_s\": %.6f,\n  \"wall_time_s\": %.6f,\n  \"sim_realtime_factor\": %.4f,\n", t, wall_s, rtf);
    fprintf(f, "  \"cpu_time_s\": %.6f,\n  \"sim_per_cpu_s\": %.4f,\n", cpu_s, cpu_s > 0 ? t / cpu_s : 0.0);
    fprintf(f, "  \"seed\": %llu,\n  \"plant_dt_s\": %.6g,\n  \"quantum_cycles\": %u,\n  \"batch_cycles\": %u,\n",
            (unsigned long long)s->cfg.seed, s->cfg.plant_dt_s, s->cfg.quantum_cycles, s->cfg.batch_cycles);
    fprintf(f, "  \"chips\": {\n");
    for (int i = 0; i < CHIP_COUNT; i++) {
        fprintf(f, "    \"%s\": {\"mcu\": \"%s\", \"cycles\": %llu, \"state\": \"%s\"}%s\n", chip_names[i],
                s->chip[i]->mmcu, (unsigned long long)s->chip[i]->cycle, state_name(s->chip[i]->state),
                i + 1 < CHIP_COUNT ? "," : "");
    }
    fprintf(f, "  },\n  \"loops\": {\n");
    json_marker(f, "master_position_loop", &s->mark_master, now, 0);
    json_marker(f, "slave0_rpm_loop", &s->mark_slave[0], s->chip[CHIP_SLAVE0]->cycle, 0);
    json_marker(f, "slave1_rpm_loop", &s->mark_slave[1], s->chip[CHIP_SLAVE1]->cycle, 1);
    fprintf(f, "  },\n  \"links\": {\n");
    for (int l = 0; l < 2; l++) {
        fprintf(f, "    \"%s\": {", s->link[l].name);
        for (int d = 0; d < 2; d++) {
            const pil_uart_dir_t *u = &s->link[l].dir[d];
            fprintf(f, "\"%s\": {\"bytes\": %llu, \"corrupted\": %llu, \"dropped\": %llu, \"overruns\": %llu, "
                       "\"baud_mismatch\": %llu, \"cycles_per_byte\": %llu, \"frames_sent\": %llu, \"frames_received\": %llu, "
                       "\"frames_rejected\": %llu, \"frames_altered\": %llu}%s",
                    d == 0 ? "to_slave" : "to_master", (unsigned long long)u->bytes, (unsigned long long)u->corrupted,
                    (unsigned long long)u->dropped, (unsigned long long)u->overruns,
                    (unsigned long long)u->baud_mismatch, (unsigned long long)u->from_uart->cycles_per_byte,
                    (unsigned long long)u->mon.frames_sent, (unsigned long long)u->mon.frames_received,
                    (unsigned long long)u->mon.frames_rejected, (unsigned long long)u->mon.frames_altered,
                    d == 0 ? ", " : "");
        }
        const uint64_t *fb = s->link[l].dir[1].mon.status_fault_bits;
        fprintf(f, ", \"status_faults\": {\"watchdog\": %llu, \"thermal\": %llu, \"overcurrent\": %llu, "
                   "\"loop_overrun\": %llu, \"bad_frame\": %llu, \"encoder\": %llu, \"slip\": %llu, \"bit7\": %llu}",
                (unsigned long long)fb[0], (unsigned long long)fb[1], (unsigned long long)fb[2], (unsigned long long)fb[3],
                (unsigned long long)fb[4], (unsigned long long)fb[5], (unsigned long long)fb[6], (unsigned long long)fb[7]);
        fprintf(f, "}%s\n", l == 0 ? "," : "");
    }
    fprintf(f, "  },\n  \"host\": {\"bytes_to_master\": %llu, \"bytes_from_master\": %llu, \"bytes_lost\": %llu, "
               "\"bytes_corrupted\": %llu, \"cycles_per_byte\": %llu},\n",
            (unsigned long long)s->host.bytes_to_master, (unsigned long long)s->host.bytes_from_master,
            (unsigned long long)s->host.bytes_lost, (unsigned long long)s->host.bytes_corrupted,
            (unsigned long long)(pil_uart_find(s->chip[CHIP_MASTER], s->host.uart)->cycles_per_byte));
    fprintf(f, "  \"gyro\": {\"frames\": %llu, \"bad_command_parity\": %llu, \"short_frames\": %llu, "
               "\"bad_parity_sent\": %llu, \"dropped\": %d},\n",
            (unsigned long long)s->gyro.frames, (unsigned long long)s->gyro.bad_cmd_parity,
            (unsigned long long)s->gyro.short_frames, (unsigned long long)s->gyro.bad_parity_sent, s->gyro.dropped);
    fprintf(f, "  \"encoders\": [");
    for (int w = 0; w < 4; w++) {
        fprintf(f, "{\"edges_out\": %llu, \"late\": %llu, \"max_delay_cycles\": %llu, \"mean_delay_cycles\": %.3f, "
                   "\"dropped\": %llu, \"frozen\": %d, \"plant_count\": %lld}%s",
                (unsigned long long)s->enc[w].edges_out, (unsigned long long)s->enc[w].edges_late,
                (unsigned long long)s->enc[w].max_delay_cycles,
                s->enc[w].edges_out ? (double)s->enc[w].sum_delay_cycles / (double)s->enc[w].edges_out : 0.0,
                (unsigned long long)s->enc[w].edges_dropped, s->enc[w].frozen, (long long)p->enc[w].count,
                w < 3 ? ", " : "");
    }
    fprintf(f, "],\n  \"plant\": {\"steps\": %llu, \"errors\": %llu, \"edges_dropped\": %llu},\n",
            (unsigned long long)s->plant_steps, (unsigned long long)s->plant_errors,
            (unsigned long long)s->plant_edges_dropped);
    fprintf(f, "  \"failsafe\": [");
    for (int sl = 0; sl < 2; sl++) {
        const pil_brake_watch_t *w = &s->watch[sl];
        fprintf(f, "{");
        json_num(f, "fault_t_s", w->fault_t_s, ", ");
        json_num(f, "brake_t_s", w->brake_t_s, ", ");
        json_num(f, "stop_t_s", w->stop_t_s, ", ");
        json_num(f, "brake_delay_s", (w->fault_t_s >= 0 && w->brake_t_s >= 0) ? w->brake_t_s - w->fault_t_s : -1, "");
        fprintf(f, "}%s", sl == 0 ? ", " : "");
    }
    fprintf(f, "],\n  \"memory\": {");
    for (int i = 0; i < CHIP_COUNT; i++) {
        fprintf(f, "%s\"%s\": [", i ? ", " : "", chip_names[i]);
        for (uint32_t k = 0; k < s->cfg.dump_count[i]; k++) {
            uint32_t a = s->cfg.dump[i][k].addr, n = s->cfg.dump[i][k].len;
            fprintf(f, "%s{\"addr\": %u, \"hex\": \"", k ? ", " : "", a);
            for (uint32_t j = 0; j < n; j++) {
                fprintf(f, "%02x", (a + j) <= s->chip[i]->ramend ? s->chip[i]->data[a + j] : 0u);
            }
            fprintf(f, "\"}");
        }
        fprintf(f, "]");
    }
    fprintf(f, "},\n  \"final\": {\"x_m\": %.6f, \"y_m\": %.6f, \"theta_rad\": %.6f}\n}\n", p->pose.x_m, p->pose.y_m,
            p->pose.theta_rad);
    fclose(f);
}

static int run(pil_sim_t *s)
{
    const avr_cycle_count_t q = s->cfg.quantum_cycles;
    const avr_cycle_count_t end = (avr_cycle_count_t)llround(s->cfg.duration_s * (double)HAL_F_CPU_HZ);
    const avr_cycle_count_t poll = (avr_cycle_count_t)(HAL_F_CPU_HZ / 5000u); /* 200 us */
    avr_cycle_count_t t = 0, next_poll = poll;
    unsigned polls = 0;
    double wall0 = now_wall_s();
    while (t < end && s->running[CHIP_MASTER] && !g_stop) {
        avr_cycle_count_t target = t + q;
        for (int i = 0; i < CHIP_COUNT; i++) {
            avr_t *a = s->chip[i];
            while (s->running[i] && a->cycle < target) {
                /* simavr 1.6's avr_run() executes instructions until run_cycle_count (the cycles
                 * to the chip's next timer, at most run_cycle_limit) is used up: clamp it to the
                 * quantum's end. A peripheral access that registers a timer resets the count to
                 * run_cycle_limit (= batch_cycles) mid-batch, so a chip can still pass the end by
                 * up to that much. */
                avr_cycle_count_t left = target - a->cycle;
                if (a->run_cycle_count > left) {
                    a->run_cycle_count = left;
                }
                int st = avr_run(a);
                if (st == cpu_Done || st == cpu_Crashed) {
                    s->running[i] = 0;
                    fprintf(stderr, "mecanav-pil: %s %s at t = %.6f s\n", chip_names[i], state_name(st),
                            (double)a->cycle / (double)HAL_F_CPU_HZ);
                }
            }
        }
        t = target;
        if (t >= next_poll) {
            next_poll += poll;
            pil_host_poll(&s->host, (double)t / (double)HAL_F_CPU_HZ);
            if (++polls % 500u == 0 && getppid() != g_parent) g_stop = 1; /* every 0.1 s simulated */
            if (s->cfg.realtime) {
                double ahead = (double)t / (double)HAL_F_CPU_HZ - (now_wall_s() - wall0);
                if (ahead > 0.002) usleep((useconds_t)(ahead * 1e6));
            }
        }
    }
    pil_host_poll(&s->host, (double)t / (double)HAL_F_CPU_HZ);
    write_summary(s, now_wall_s() - wall0);
    return 0;
}

int main(int argc, char **argv)
{
    if (argc < 2 || !strcmp(argv[1], "-h") || !strcmp(argv[1], "--help")) {
        fprintf(stderr, "usage: mecanav-pil CONFIG [key=value ...]  (keys: docs/pil.md)\n");
        return 2;
    }
    static pil_sim_t sim;
    pil_config_default(&sim.cfg);
    if (pil_config_load(&sim.cfg, argv[1]) != 0) return 2;
    for (int i = 2; i < argc; i++) {
        char *eq = strchr(argv[i], '=');
        if (eq == NULL) {
            fprintf(stderr, "mecanav-pil: expected key=value, got '%s'\n", argv[i]);
            return 2;
        }
        *eq = '\0';
        const int r = pil_config_set(&sim.cfg, argv[i], eq + 1);
        if (r != 0) {
            if (r == -2) {
                fprintf(stderr, "mecanav-pil: unknown key '%s' (keys: docs/pil.md)\n", argv[i]);
            } else {
                fprintf(stderr, "mecanav-pil: bad value %s=%s (allowed: %s)\n", argv[i], eq + 1,
                        pil_config_allowed(argv[i]));
            }
            return 2;
        }
    }
    signal(SIGTERM, on_signal);
    signal(SIGINT, on_signal);
    if (die_with_parent() != 0) return 4;
    pil_chip_logger(sim.cfg.verbose);
    if (setup(&sim) != 0) return 1;
    int rc = run(&sim);
    if (sim.truth) fclose(sim.truth);
    pil_host_close(&sim.host);
    for (int i = 0; i < CHIP_COUNT; i++) {
        if (sim.chip[i]->state == cpu_Crashed) rc = 3;
    }
    return rc;
}
