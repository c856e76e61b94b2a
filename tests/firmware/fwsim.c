/*
 * tests/firmware/fwsim.c - the firmware's simavr tests and cycle measurements (host program).
 *
 * Runs the real ELF files (build/firmware/slave.elf, master.elf, master-bench.elf, slave-x1.elf)
 * on the PIL harness's parts (pil/src): chip loading (pil_chip), symbols (pil_elf), the ADXRS450
 * on the master's SPI (pil_adxrs450), the LMD18200 inputs (pil_lmd18200) and the encoder pins
 * (pil_encoder) of each slave motor, serial cables between two chips (pil_uart_link) and the
 * harness's own end of a USART (pil_uart_port). What is this file's own:
 *   - the tests, and the stand-ins they need: a first-order DC motor per slave motor (tau 50 ms,
 *     free speed 52.9 rad/s, 4 % friction) whose shaft angle gives the encoder edges, and a fake
 *     slave that answers the master's setpoint frames with status frames;
 *   - the cycle accounting: every board is stepped one instruction at a time; idle = cycles with
 *     the PC inside hal_tick_wait (CPU load = 1 - idle), ISR durations from the vector to the
 *     return, loop durations from the marker pins (interrupt handlers inside them subtracted),
 *     and a flat profile per function inside a marker.
 *
 * Usage: fwsim test BUILD_DIR [slave|gyro|gyrocal|faults|link]   exit 1 on a failure
 *        fwsim cycles BUILD_DIR OUT.json                          measure and write cycles.json
 */
#define _GNU_SOURCE
#include <math.h>
#include <stdarg.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <stddef.h>
#include <string.h>

#include <avr_ioport.h>
#include <sim_avr.h>
#include <sim_irq.h>

#include "adxrs450.h"
#include "diag.h"
#include "slave_diag.h"
#include "fwlink.h"
#include "mecanav/odometry.h"
#include "mecanav/posctl.h"
#include "hal/pins.h"
#include "pil_adxrs450.h"
#include "pil_chip.h"
#include "pil_elf.h"
#include "pil_encoder.h"
#include "pil_lmd18200.h"
#include "pil_uart_link.h"
#include "pil_uart_port.h"

#define F_HZ 16000000.0
#define TWO_PI 6.283185307179586

static int g_failures;
static bool g_verbose;

static void check(bool ok, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    printf("  %s ", ok ? "ok  " : "FAIL");
    vprintf(fmt, ap);
    printf("\n");
    va_end(ap);
    if (!ok) {
        g_failures++;
    }
}

/* A symbol of an ELF the tests cannot do without: value and size, or the program ends. */
static uint32_t need_symbol(const char *elf, const char *name, uint32_t *size)
{
    uint32_t value = 0, sz = 0;
    if (pil_elf_symbol(elf, name, &value, &sz) != 1) {
        fprintf(stderr, "fwsim: no symbol %s in %s\n", name, elf);
        exit(2);
    }
    if (size) {
        *size = sz;
    }
    return value;
}

/* ------------------------------------------------------------------------------------------ */
/* Boards                                                                                      */

enum { MAX_VEC = 64, MAX_MARK = 4, MAX_SYMS = 1024 };

/* Flat profile of the code inside one marker's pulses: cycles and calls per function. */
typedef struct prof_sym {
    uint32_t lo, hi;
    char name[48];
} prof_sym_t;

typedef struct profile {
    prof_sym_t *sym;
    int nsym;
    uint64_t cycles[MAX_MARK][MAX_SYMS];
    uint64_t calls[MAX_MARK][MAX_SYMS];
    uint64_t pulses[MAX_MARK];
    uint64_t *pc_cycles; /* marker 0, per byte address (FWSIM_PC_PROFILE=file dumps it); or NULL */
} profile_t;

typedef struct mark_stat {
    uint64_t rise, rise_isr;       /* cycle and ISR-cycle total at the rising edge */
    int tag;
    uint64_t n, sum, max;          /* pulse width without the interrupt handlers inside it */
    uint64_t sum_raw, max_raw;     /* pulse width as seen on the pin */
    uint64_t tag_n[4], tag_sum[4], tag_max[4];
    uint64_t gap_max;              /* longest time between two rising edges */
} mark_stat_t;

typedef struct board {
    avr_t *avr;
    const char *name;
    /* accounting */
    uint32_t idle_lo, idle_hi;     /* hal_tick_wait byte address range */
    uint64_t acc_total, acc_idle;  /* cycles since accounting was (re)started */
    bool accounting;
    /* interrupt handlers: from the vector to the return, per vector (4-byte vectors); handlers
     * may nest (the slave's tick handler re-enables interrupts): a stack, exclusive times */
    uint32_t vec_bytes;            /* size of the vector table */
    int isr_depth;
    int isr_vec_stack[8];
    uint16_t isr_sp_stack[8];
    uint64_t isr_start_stack[8];
    uint64_t isr_child_stack[8];   /* cycles of handlers nested inside */
    int isr_active;                /* innermost vector number, or -1 */
    int profile_vec;               /* the profile includes this handler's own cycles (-1 = none) */
    uint64_t isr_cycles_all;       /* exclusive handler cycles since load, added at each return */
    uint64_t isr_n[MAX_VEC], isr_sum[MAX_VEC], isr_max[MAX_VEC];
    /* marker pulses */
    mark_stat_t mark[MAX_MARK];
    bool mark_record;
    uint32_t tag_addr;             /* data address of the tag byte (odometry mode), 0 = none */
    profile_t *prof;               /* NULL = no profiling */
    uint8_t marks_high;            /* bit k: marker k is high */
} board_t;

/* The USARTs' real frame time (pil_uart_fix_timing), re-read every 100 us: the firmware sets its
 * bit rates after reset. */
static avr_cycle_count_t uart_timing_tick(avr_t *avr, avr_cycle_count_t when, void *param)
{
    (void)param;
    for (char u = '0'; u <= '3'; u++) {
        pil_uart_fix_timing(avr, u);
    }
    return when + (avr_cycle_count_t)(F_HZ / 10000.0);
}

static void board_load(board_t *b, const char *elf, const char *mcu, const char *name)
{
    memset(b, 0, sizeof *b);
    b->name = name;
    b->isr_active = -1;
    b->profile_vec = -1;
    b->vec_bytes = strcmp(mcu, "atmega32") == 0 ? 21 * 4 : 57 * 4;
    b->avr = pil_chip_load("fwsim", elf, mcu, (uint32_t)F_HZ);
    if (!b->avr) {
        exit(2);
    }
    b->avr->log = 0;
    avr_cycle_timer_register(b->avr, 1, uart_timing_tick, NULL);
    uint32_t s;
    b->idle_lo = need_symbol(elf, "hal_tick_wait", &s);
    b->idle_hi = b->idle_lo + s;
}

static inline uint16_t board_sp(const board_t *b) { return (uint16_t)(b->avr->data[R_SPL] | (b->avr->data[R_SPH] << 8)); }

static int sym_find(const profile_t *p, uint32_t pc)
{
    int lo = 0, hi = p->nsym - 1;
    while (lo <= hi) {
        int mid = (lo + hi) / 2;
        if (pc < p->sym[mid].lo) {
            hi = mid - 1;
        } else if (pc >= p->sym[mid].hi) {
            lo = mid + 1;
        } else {
            return mid;
        }
    }
    return -1;
}

static int sym_cmp(const void *a, const void *b)
{
    const prof_sym_t *x = a, *y = b;
    return x->lo < y->lo ? -1 : x->lo > y->lo;
}

static int profile_add(const pil_elf_sym_t *sym, void *ctx)
{
    profile_t *p = ctx;
    if (sym->is_code && sym->size > 0 && sym->value < 0x800000u && p->nsym < MAX_SYMS) {
        prof_sym_t *ps = &p->sym[p->nsym++];
        ps->lo = sym->value;
        ps->hi = sym->value + sym->size;
        snprintf(ps->name, sizeof ps->name, "%.47s", sym->name);
    }
    return 0;
}

static profile_t *profile_load(const char *elf)
{
    profile_t *p = calloc(1, sizeof *p);
    p->sym = calloc(MAX_SYMS, sizeof *p->sym);
    if (pil_elf_each_symbol(elf, profile_add, p) != 0) {
        exit(2);
    }
    qsort(p->sym, (size_t)p->nsym, sizeof *p->sym, sym_cmp);
    if (getenv("FWSIM_PC_PROFILE")) {
        p->pc_cycles = calloc(1u << 18, sizeof *p->pc_cycles);
    }
    return p;
}

/* One instruction (plus the timers and interrupt dispatch simavr does after it). */
static void board_step(board_t *b)
{
    avr_t *avr = b->avr;
    uint32_t pc = avr->pc;
    uint64_t c0 = avr->cycle;
    avr_run(avr);
    uint64_t dc = avr->cycle - c0;
    if (b->accounting) {
        b->acc_total += dc;
        if (pc >= b->idle_lo && pc < b->idle_hi) {
            b->acc_idle += dc;
        }
    }
    if (b->prof && b->marks_high && (b->isr_active < 0 || b->isr_active == b->profile_vec)) {
        if (b->prof->pc_cycles && (b->marks_high & 1u) && pc < (1u << 18)) {
            b->prof->pc_cycles[pc] += dc;
        }
        int k = sym_find(b->prof, pc);
        if (k >= 0) {
            for (int m = 0; m < MAX_MARK; m++) {
                /* marker 0 may live in the profiled handler; the others are main-loop code */
                if ((b->marks_high & (1u << m)) && (m == 0 || b->isr_active < 0)) {
                    b->prof->cycles[m][k] += dc;
                    if (pc == b->prof->sym[k].lo) {
                        b->prof->calls[m][k]++;
                    }
                }
            }
        }
    }
    if (b->isr_depth > 0 && board_sp(b) == (uint16_t)(b->isr_sp_stack[b->isr_depth - 1] + b->avr->address_size) &&
        avr->pc >= b->vec_bytes) {
        /* returned: SP back above the pushed return address. simavr charges no cycles for the
         * interrupt response; the 4 cycles of the hardware's response are added here. */
        int i = --b->isr_depth;
        uint64_t total = avr->cycle - b->isr_start_stack[i] + 4u;
        uint64_t d = total - b->isr_child_stack[i];
        int k = b->isr_vec_stack[i];
        b->isr_cycles_all += d;
        if (i > 0) {
            b->isr_child_stack[i - 1] += total;
        }
        if (b->accounting && k < MAX_VEC) {
            b->isr_n[k]++;
            b->isr_sum[k] += d;
            if (d > b->isr_max[k]) {
                b->isr_max[k] = d;
            }
        }
        b->isr_active = b->isr_depth ? b->isr_vec_stack[b->isr_depth - 1] : -1;
    }
    if (avr->pc < b->vec_bytes && avr->pc >= 4 && !(pc < b->vec_bytes) && b->isr_depth < 8) {
        int i = b->isr_depth++;
        b->isr_vec_stack[i] = (int)(avr->pc / 4);
        b->isr_sp_stack[i] = board_sp(b);
        b->isr_start_stack[i] = avr->cycle;
        b->isr_child_stack[i] = 0;
        b->isr_active = b->isr_vec_stack[i];
    }
}

static void acc_start(board_t *b)
{
    b->accounting = true;
    b->acc_total = b->acc_idle = 0;
    memset(b->isr_n, 0, sizeof b->isr_n);
    memset(b->isr_sum, 0, sizeof b->isr_sum);
    memset(b->isr_max, 0, sizeof b->isr_max);
    for (int k = 0; k < MAX_MARK; k++) {
        mark_stat_t *m = &b->mark[k];
        uint64_t rise = m->rise, rise_isr = m->rise_isr;
        int tag = m->tag;
        memset(m, 0, sizeof *m);
        m->rise = rise;
        m->rise_isr = rise_isr;
        m->tag = tag;
    }
    b->mark_record = true;
}

static double load_pct(const board_t *b) { return b->acc_total ? 100.0 * (double)(b->acc_total - b->acc_idle) / (double)b->acc_total : 0; }

static double mark_mean(const board_t *b, int k) { return b->mark[k].n ? (double)b->mark[k].sum / (double)b->mark[k].n : 0; }

typedef struct mark_ref {
    board_t *b;
    int k;
} mark_ref_t;

static void mark_cb(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    mark_ref_t *r = param;
    board_t *b = r->b;
    mark_stat_t *m = &b->mark[r->k];
    /* handlers that returned during the pulse; the one the marker itself runs in (the slave's
     * tick handler) returns after the pulse, so it is not subtracted */
    uint64_t isr = b->isr_cycles_all;
    if (value) {
        b->marks_high |= (uint8_t)(1u << r->k);
        if (b->prof) {
            b->prof->pulses[r->k]++;
        }
        if (m->rise && b->avr->cycle - m->rise > m->gap_max) {
            m->gap_max = b->avr->cycle - m->rise;
        }
        m->rise = b->avr->cycle;
        m->rise_isr = isr;
        m->tag = b->tag_addr ? b->avr->data[b->tag_addr] & 3 : 0;
    } else if (!value) {
        b->marks_high &= (uint8_t)~(1u << r->k);
    }
    if (!value && m->rise && b->mark_record) {
        uint64_t raw = b->avr->cycle - m->rise;
        uint64_t d = raw - (isr - m->rise_isr);
        m->n++;
        m->sum += d;
        m->sum_raw += raw;
        if (d > m->max) {
            m->max = d;
        }
        if (raw > m->max_raw) {
            m->max_raw = raw;
        }
        m->tag_n[m->tag]++;
        m->tag_sum[m->tag] += d;
        if (d > m->tag_max[m->tag]) {
            m->tag_max[m->tag] = d;
        }
    }
}

static void watch_marker(board_t *b, char port, int bit, int k)
{
    mark_ref_t *r = calloc(1, sizeof *r); /* lives as long as the board (freed at exit) */
    r->b = b;
    r->k = k;
    avr_irq_register_notify(avr_io_getirq(b->avr, AVR_IOCTL_IOPORT_GETIRQ(port), bit), mark_cb, r);
}

/* ------------------------------------------------------------------------------------------ */
/* Slave: 2 x (LMD18200 inputs -> first-order DC motor -> encoder edges)                       */

/* ATmega32 PORTB (I/O address + 0x20, avr/iom32.h): the DIR and BRAKE pins the checks read. */
enum { M32_PORTB = 0x38 };

typedef struct motor {
    double w_radps;        /* wheel speed */
    double theta_m_rad;    /* motor shaft angle */
    long quarter;          /* quarter-period index of the encoder signals */
    long a_edges;          /* signed count of A edges = what an exact x2 decoder counts */
    long a_toggles;        /* unsigned number of A edges */
    bool forced;           /* speed forced (edge-rate tests): dynamics off */
    double duty;           /* last applied bridge voltage fraction -1..1 */
} motor_t;

typedef struct slave_sim {
    board_t b;
    motor_t m[2];
    uint32_t step_cycles;
    double tau_s, free_radps, friction;
    pil_lmd18200_t drv;
    pil_encoder_t enc[2];
    uint64_t both_braked_at; /* first cycle both BRAKE pins were high after arming */
    bool brake_armed;
    /* link to the harness (when no master) */
    pil_uart_port_t port;
    fw_link_t link;         /* harness side: decoder of status frames, encoder of setpoints */
    bool send_q;            /* setpoints as SLAVE_SETPOINT_Q (2^-8 rad/s) instead of float */
    mn_msg_slave_status_t last_status;
    unsigned statuses;
} slave_sim_t;

/* Quadrature levels of a quarter-period index: 0: A0 B0, 1: A1 B0, 2: A1 B1, 3: A0 B1 (A leads B
 * when the index increases). */
static uint8_t quad_a(long quarter) { return (uint8_t)(((quarter & 3) == 1 || (quarter & 3) == 2) ? 1 : 0); }
static uint8_t quad_b(long quarter) { return (uint8_t)((quarter & 3) >= 2 ? 1 : 0); }

/* The motors over the next step [when, when + step] with the bridge inputs sampled now (the PIL's
 * zero-order hold); each encoder edge goes to the pins at the cycle the shaft crosses it. */
static avr_cycle_count_t plant_tick(avr_t *avr, avr_cycle_count_t when, void *param)
{
    (void)avr;
    slave_sim_t *s = param;
    double dt = s->step_cycles / F_HZ;
    pil_motor_in_t in[2];
    pil_lmd18200_sample(&s->drv, in);
    for (int k = 0; k < 2; k++) {
        motor_t *m = &s->m[k];
        if (!m->forced) {
            double target;
            if (in[k].brake) {
                /* BRAKE with PWM high: motor shorted (speed decays with tau); with PWM low:
                 * all switches off, the motor coasts on friction only */
                target = in[k].duty >= 1.0 ? 0 : m->w_radps * 0.999;
                m->duty = 0;
            } else {
                m->duty = in[k].dir ? in[k].duty : -in[k].duty;
                double fr = m->w_radps > 0.05 ? s->friction : (m->w_radps < -0.05 ? -s->friction : 0);
                target = s->free_radps * (m->duty - fr);
            }
            m->w_radps += (target - m->w_radps) * dt / s->tau_s;
        }
        const double quarter_rad = TWO_PI / 2048.0;
        double th0 = m->theta_m_rad;
        m->theta_m_rad += 15.0 * m->w_radps * dt; /* motor shaft = wheel x 15 (gearhead) */
        long q = (long)floor(m->theta_m_rad / quarter_rad);
        while (q != m->quarter) {
            long prev = m->quarter;
            m->quarter += (q > m->quarter) ? 1 : -1;
            /* an A edge happens between quarters 0|1 and 2|3 (mod 4) */
            long lo = prev < m->quarter ? prev : m->quarter;
            if ((lo & 1) == 0) {
                m->a_edges += (m->quarter > prev) ? 1 : -1;
                m->a_toggles++;
            }
            double frac = ((double)(lo + 1) * quarter_rad - th0) / (m->theta_m_rad - th0);
            frac = frac < 0 ? 0 : (frac > 1 ? 1 : frac);
            avr_cycle_count_t at = when + (avr_cycle_count_t)llround(frac * s->step_cycles);
            pil_encoder_push(&s->enc[k], at > when ? at : when + 1, quad_a(m->quarter), quad_b(m->quarter));
        }
    }
    if (s->brake_armed && !s->both_braked_at && in[0].brake && in[1].brake) {
        s->both_braked_at = when;
    }
    return when + s->step_cycles;
}

static void status_byte(void *ctx, uint8_t byte)
{
    slave_sim_t *s = ctx;
    mn_proto_msg_t msg;
    if (fw_link_push(&s->link, byte, &msg) == MN_PROTO_MSG && msg.type == MN_MSG_SLAVE_STATUS) {
        s->last_status = msg.u.status;
        s->statuses++;
        if (g_verbose) {
            printf("    [status %u at %.3f ms, ack_seq %u]\n", s->statuses, s->b.avr->cycle * 1000.0 / F_HZ,
                   msg.u.status.ack_seq);
        }
    }
}

static pil_pin_t pin_of(char port, int bit) { return (pil_pin_t){port, (uint8_t)bit}; }

/* Slave with its motors; harness: its USART talks to the harness (else a master is wired to it). */
static void slave_init(slave_sim_t *s, const char *elf, const char *name, bool harness)
{
    memset(s, 0, sizeof *s);
    board_load(&s->b, elf, "atmega32", name);
    s->step_cycles = 8;
    s->tau_s = 0.05;
    s->free_radps = 52.9;
    s->friction = 0.04;
    const pil_motor_pins_t mp[2] = {
        {pin_of(HAL_SLV_M0_DIR_PORT, HAL_SLV_M0_DIR_BIT), pin_of(HAL_SLV_M0_BRAKE_PORT, HAL_SLV_M0_BRAKE_BIT), 1},
        {pin_of(HAL_SLV_M1_DIR_PORT, HAL_SLV_M1_DIR_BIT), pin_of(HAL_SLV_M1_BRAKE_PORT, HAL_SLV_M1_BRAKE_BIT), 1},
    };
    if (pil_lmd18200_init(s->b.avr, &s->drv, mp) != 0 ||
        pil_encoder_init(s->b.avr, &s->enc[0], pin_of(HAL_SLV_ENC0_A_PORT, HAL_SLV_ENC0_A_BIT),
                         pin_of(HAL_SLV_ENC0_B_PORT, HAL_SLV_ENC0_B_BIT), quad_a(0), quad_b(0)) != 0 ||
        pil_encoder_init(s->b.avr, &s->enc[1], pin_of(HAL_SLV_ENC1_A_PORT, HAL_SLV_ENC1_A_BIT),
                         pin_of(HAL_SLV_ENC1_B_PORT, HAL_SLV_ENC1_B_BIT), quad_a(0), quad_b(0)) != 0) {
        fprintf(stderr, "fwsim: cannot wire the motors of %s\n", name);
        exit(2);
    }
    watch_marker(&s->b, HAL_SLV_MARK_PORT, HAL_SLV_MARK_RPM_BIT, 0);
    s->b.profile_vec = 4; /* TIMER2_COMP_vect: the RPM loop runs in it */
    watch_marker(&s->b, HAL_SLV_MARK_PORT, HAL_SLV_MARK_LINK_BIT, 1);
    avr_cycle_timer_register(s->b.avr, s->step_cycles, plant_tick, s);
    fw_link_init(&s->link);
    if (harness && pil_uart_port_init(&s->port, s->b.avr, (char)('0' + HAL_SLV_UART), status_byte, s) != 0) {
        fprintf(stderr, "fwsim: %s has no USART%d\n", name, HAL_SLV_UART);
        exit(2);
    }
}

/* rad/s -> 2^-8 rad/s, nearest, saturated to int16 */
static int16_t q8_radps(double w)
{
    double q = floor(w * 256.0 + 0.5);
    return (int16_t)(q > 32767 ? 32767 : (q < -32768 ? -32768 : q));
}

/* enable: 1 = RPM loops on, 0 = brake. Float or fixed-point frame after s->send_q. */
static void slave_send(slave_sim_t *s, double w0, double w1, int enable)
{
    if (s->send_q) {
        const mn_msg_slave_setpoint_q_t sp = {{q8_radps(w0), q8_radps(w1)},
                                              (uint8_t)(enable ? MN_SETPOINT_ENABLE : MN_SETPOINT_BRAKE)};
        uint8_t f[MN_PROTO_SETPOINT_Q_ENCODED];
        pil_uart_port_send(&s->port, f, fw_link_encode_setpoint_q(&s->link, &sp, f, sizeof f));
        return;
    }
    mn_proto_msg_t msg;
    memset(&msg, 0, sizeof msg);
    msg.type = MN_MSG_SLAVE_SETPOINT;
    msg.u.setpoint.w_radps[0] = w0;
    msg.u.setpoint.w_radps[1] = w1;
    msg.u.setpoint.flags = enable ? MN_SETPOINT_ENABLE : MN_SETPOINT_BRAKE;
    uint8_t f[MN_PROTO_MAX_ENCODED];
    pil_uart_port_send(&s->port, f, fw_link_encode(&s->link, &msg, f, sizeof f));
}

/* One uint16_t counter of a slave's fw_slave_diag, read from its RAM by symbol. */
static unsigned slave_diag(const slave_sim_t *s, const char *elf, size_t offset)
{
    uint32_t sz;
    uint32_t a = need_symbol(elf, "fw_slave_diag", &sz);
    if (sz != sizeof(fw_slave_diag_t)) {
        fprintf(stderr, "fwsim: fw_slave_diag in %s is %u bytes, not %zu\n", elf, (unsigned)sz, sizeof(fw_slave_diag_t));
        exit(2);
    }
    const uint8_t *p = s->b.avr->data + pil_elf_data_addr(a) + offset;
    return (unsigned)(p[0] | (p[1] << 8));
}

/* Run one board until its cycle counter reaches `until`. A board that stopped (crashed, or
 * `cli; sleep`) ends the program: every later result would be meaningless. */
static void run_until(board_t *b, uint64_t until)
{
    while (b->avr->cycle < until) {
        if (b->avr->state == cpu_Done || b->avr->state == cpu_Crashed) {
            printf("  FAIL %s stopped (%s) at pc 0x%05x, cycle %llu\n", b->name,
                   b->avr->state == cpu_Crashed ? "crashed" : "done", (unsigned)b->avr->pc,
                   (unsigned long long)b->avr->cycle);
            exit(1);
        }
        board_step(b);
    }
}

/* Run the slave for ms milliseconds, sending a setpoint every period_ms (0 = none). */
static void slave_run_ms(slave_sim_t *s, double ms, double w0, double w1, int enable, double period_ms)
{
    uint64_t end = s->b.avr->cycle + (uint64_t)(ms * F_HZ / 1000.0);
    uint64_t next = s->b.avr->cycle;
    while (s->b.avr->cycle < end) {
        if (period_ms > 0 && s->b.avr->cycle >= next) {
            slave_send(s, w0, w1, enable);
            next += (uint64_t)(period_ms * F_HZ / 1000.0);
        }
        uint64_t until = period_ms > 0 && next < end ? next : end;
        run_until(&s->b, until);
    }
}

/* ------------------------------------------------------------------------------------------ */
/* Slave tests                                                                                 */

/* Run ms milliseconds with setpoints every 10 ms; mean plant wheel speeds over that time. */
static void mean_speeds(slave_sim_t *s, double ms, double w0, double w1, double mean[2])
{
    double sum[2] = {0, 0};
    int n = 0;
    for (int i = 0; i < (int)ms; i++) {
        if (i % 10 == 0) {
            slave_send(s, w0, w1, 1);
        }
        slave_run_ms(s, 1, w0, w1, 1, 0);
        sum[0] += s->m[0].w_radps;
        sum[1] += s->m[1].w_radps;
        n++;
    }
    mean[0] = sum[0] / n;
    mean[1] = sum[1] / n;
}

static void test_slave_rpm(const char *dir)
{
    char elf[1024];
    snprintf(elf, sizeof elf, "%s/slave.elf", dir);
    printf("slave: RPM loop on a simulated DC motor (tau 50 ms, free speed 52.9 rad/s, friction 4 %%)\n");
    slave_sim_t *s = calloc(1, sizeof *s);
    slave_init(s, elf, "slave", true);
    slave_run_ms(s, 20, 0, 0, 0, 0);
    uint8_t portb = s->b.avr->data[M32_PORTB];
    check(((portb >> HAL_SLV_M0_BRAKE_BIT) & 1) && ((portb >> HAL_SLV_M1_BRAKE_BIT) & 1),
          "motors braked at boot before any setpoint (PORTB=0x%02x)", portb);
    const double sp0 = 20.0, sp1 = -12.0;
    slave_run_ms(s, 800, sp0, sp1, 1, 10);
    double mean[2];
    mean_speeds(s, 200, sp0, sp1, mean);
    double w0 = mean[0], w1 = mean[1];
    check(fabs(w0 - sp0) < 0.02 * fabs(sp0), "motor 0 settles at %.3f rad/s for setpoint %.1f (within 2 %%)", w0, sp0);
    check(fabs(w1 - sp1) < 0.02 * fabs(sp1), "motor 1 settles at %.3f rad/s for setpoint %.1f (within 2 %%)", w1, sp1);
    /* with the friction offset, feedforward alone would give free*(sp/free - 0.04) = sp - 2.1 */
    check(s->statuses > 90, "slave answered %u status frames to ~100 setpoint frames", s->statuses);
    check(slave_diag(s, elf, offsetof(fw_slave_diag_t, overruns)) == 0 && s->b.mark[0].gap_max < 1.1e-3 * F_HZ,
          "no RPM-loop overrun, longest period %.3f ms (< 1.1)", s->b.mark[0].gap_max * 1000.0 / F_HZ);
    long true0 = s->m[0].a_edges, true1 = s->m[1].a_edges;
    slave_run_ms(s, 0.5, sp0, sp1, 1, 0);
    slave_send(s, sp0, sp1, 1);
    unsigned before = s->statuses;
    slave_run_ms(s, 5, sp0, sp1, 1, 0);
    check(s->statuses == before + 1, "one status frame answers one setpoint frame (within 5 ms)");
    long c0 = s->last_status.counts[0], c1 = s->last_status.counts[1];
    long t0 = s->m[0].a_edges, t1 = s->m[1].a_edges; /* 5 ms later */
    /* counts in the status were latched within the last 1 ms tick before the setpoint arrived */
    check(c0 >= true0 && c0 <= t0 + 1 && c1 <= true1 && c1 >= t1 - 1,
          "reported counts %ld/%ld lie between the plant's true x2 counts before (%ld/%ld) and after (%ld/%ld)", c0, c1,
          true0, true1, t0, t1);
    check(fabs(s->last_status.speed_radps[0] - sp0) < 0.05 * fabs(sp0),
          "reported wheel speed %.3f rad/s matches the plant (setpoint %.1f)", s->last_status.speed_radps[0], sp0);

    printf("slave: link watchdog brakes when the master goes silent\n");
    uint8_t portb_run = s->b.avr->data[M32_PORTB];
    check(!((portb_run >> HAL_SLV_M0_BRAKE_BIT) & 1) && !((portb_run >> HAL_SLV_M1_BRAKE_BIT) & 1),
          "brakes released while setpoints arrive");
    s->brake_armed = true;
    slave_run_ms(s, 120, 0, 0, 0, 0); /* master silent */
    uint64_t last = s->port.last_delivery_cycle;
    double latency_ms = s->both_braked_at ? (double)(s->both_braked_at - last) * 1000.0 / F_HZ : -1;
    check(s->both_braked_at != 0 && latency_ms > 0 && latency_ms < 50.0,
          "both motors braked %.2f ms after the last byte from the master (< 50 ms)", latency_ms);
    check(fabs(s->m[0].w_radps) < 0.2 * sp0, "motor 0 decelerated under the brake (%.2f rad/s)", s->m[0].w_radps);
    slave_run_ms(s, 100, sp0, sp1, 1, 10);
    portb = s->b.avr->data[M32_PORTB];
    check(!((portb >> HAL_SLV_M0_BRAKE_BIT) & 1), "driving again once setpoints return");
    avr_terminate(s->b.avr);
    free(s);
}

/* The RPM loop closed on SLAVE_SETPOINT_Q frames (the fixed-point master's frame): the same
 * settling as on float frames (test_slave_rpm's 2 % tolerance, and the two runs agree within
 * it), every frame acknowledged, and BRAKE obeyed. */
static void test_slave_rpm_q(const char *dir)
{
    char elf[1024];
    snprintf(elf, sizeof elf, "%s/slave.elf", dir);
    printf("slave: RPM loop on SLAVE_SETPOINT_Q frames, against the same run on float frames\n");
    const double sp0 = 20.0, sp1 = -12.0;
    double mean[2][2];
    unsigned statuses[2], acked[2], sent[2];
    for (int q = 0; q < 2; q++) {
        slave_sim_t *s = calloc(1, sizeof *s);
        slave_init(s, elf, q ? "slave-q" : "slave-f", true);
        s->send_q = q;
        slave_run_ms(s, 20, 0, 0, 0, 0);
        slave_run_ms(s, 800, sp0, sp1, 1, 10);
        mean_speeds(s, 200, sp0, sp1, mean[q]);
        slave_run_ms(s, 5, sp0, sp1, 1, 0); /* the last status arrives */
        statuses[q] = s->statuses;
        acked[q] = s->last_status.ack_seq;
        sent[q] = (uint8_t)(s->link.tx_seq - 1u);
        if (q) {
            check(fabs(mean[1][0] - sp0) < 0.02 * fabs(sp0) && fabs(mean[1][1] - sp1) < 0.02 * fabs(sp1),
                  "Q frames: motors settle at %.3f / %.3f rad/s for %.1f / %.1f (within 2 %%)", mean[1][0],
                  mean[1][1], sp0, sp1);
            check(fabs(mean[1][0] - mean[0][0]) < 0.02 * fabs(sp0) && fabs(mean[1][1] - mean[0][1]) < 0.02 * fabs(sp1),
                  "same speeds as on float frames (%.3f / %.3f rad/s, within 2 %%)", mean[0][0], mean[0][1]);
            check(statuses[1] > 90 && statuses[1] == statuses[0] && acked[1] == sent[1],
                  "every Q frame answered like a float one (%u / %u status frames, ack_seq %u = last seq %u)",
                  statuses[1], statuses[0], acked[1], sent[1]);
            slave_run_ms(s, 30, 0, 0, 0, 10); /* Q frames with BRAKE */
            uint8_t portb = s->b.avr->data[M32_PORTB];
            check(((portb >> HAL_SLV_M0_BRAKE_BIT) & 1) && ((portb >> HAL_SLV_M1_BRAKE_BIT) & 1) &&
                      slave_diag(s, elf, offsetof(fw_slave_diag_t, watchdog_trips)) == 0,
                  "BRAKE in a Q frame brakes both motors (not the watchdog)");
        }
        avr_terminate(s->b.avr);
        free(s);
    }
}

/* The shaft oscillating about an edge of A (a motor held at rest vibrates), then a run up to
 * speed (decoder in x1) and a quick reversal: every edge counted exactly. */
static void test_slave_dither(const char *dir)
{
    char elf[1024];
    snprintf(elf, sizeof elf, "%s/slave.elf", dir);
    printf("slave: encoder dither at rest, speed-up, reversal (adaptive x2/x1 decoding)\n");
    slave_sim_t *s = calloc(1, sizeof *s);
    slave_init(s, elf, "slave", true);
    s->step_cycles = 4;
    s->m[0].forced = s->m[1].forced = true;
    slave_run_ms(s, 10, 0, 0, 0, 0);
    /* quarter period of the motor angle = 2 pi / 2048; put the shaft 0.2 quarter before an A edge
     * and swing it +-0.6 quarter at 300 Hz: A toggles back and forth, B never moves */
    const double quarter = TWO_PI / 2048.0;
    s->m[0].theta_m_rad = s->m[1].theta_m_rad = 0.8 * quarter;
    const double amp = 0.6 * quarter, f = 300.0;
    for (int i = 0; i < 100 * 8; i++) { /* 100 ms in 1/8 ms steps */
        double t = i / 8000.0;
        double w_motor = amp * TWO_PI * f * cos(TWO_PI * f * t); /* d/dt of amp sin(2 pi f t) */
        s->m[0].w_radps = w_motor / 15.0;
        s->m[1].w_radps = -w_motor / 15.0;
        slave_run_ms(s, 0.125, 0, 0, 0, 0);
    }
    s->m[0].w_radps = s->m[1].w_radps = 0;
    slave_run_ms(s, 10, 0, 0, 0, 0);
    slave_send(s, 0, 0, 0);
    slave_run_ms(s, 8, 0, 0, 0, 0);
    check(s->m[0].a_edges == s->last_status.counts[0] && s->m[1].a_edges == s->last_status.counts[1] &&
              s->statuses > 0 && s->m[0].a_toggles >= 50 && s->m[1].a_toggles >= 50,
          "dither: counted %ld/%ld, plant %ld/%ld after %ld/%ld A edges back and forth", (long)s->last_status.counts[0],
          (long)s->last_status.counts[1], s->m[0].a_edges, s->m[1].a_edges, s->m[0].a_toggles, s->m[1].a_toggles);
    /* up to 20 rad/s (50 000 edges/s: x1 engaged), down, reverse to -20 within 40 ms, stop */
    for (int i = 0; i <= 200; i++) {
        double w = 20.0 * (i < 50 ? i / 50.0 : (i < 100 ? 1.0 : (i < 140 ? 1.0 - 2.0 * (i - 100) / 40.0 : -1.0)));
        if (i == 200) {
            w = 0;
        }
        s->m[0].w_radps = w;
        s->m[1].w_radps = -0.9 * w;
        slave_run_ms(s, 1, 0, 0, 0, 0);
    }
    for (int k = 9; k >= 0; k--) {
        slave_run_ms(s, 1, 0, 0, 0, 0);
    }
    slave_run_ms(s, 10, 0, 0, 0, 0);
    slave_send(s, 0, 0, 0);
    slave_run_ms(s, 8, 0, 0, 0, 0);
    check(s->m[0].a_edges == s->last_status.counts[0] && s->m[1].a_edges == s->last_status.counts[1],
          "run up, reversal, stop: counted %ld/%ld, plant %ld/%ld", (long)s->last_status.counts[0],
          (long)s->last_status.counts[1], s->m[0].a_edges, s->m[1].a_edges);
    avr_terminate(s->b.avr);
    free(s);
}

/* Highest encoder edge rate decoded without a miss, both motors at once, RPM loop running. */
static double slave_edge_limit(const char *elf, double *rates, int nrates, bool print)
{
    double best = 0;
    for (int i = 0; i < nrates; i++) {
        slave_sim_t *s = calloc(1, sizeof *s);
        slave_init(s, elf, "slave", true);
        s->step_cycles = 2;
        /* a_edges per second = motor rev/s * 1024 = w_wheel / 2pi * 15 * 1024 */
        double w = rates[i] / (15.0 * 1024.0) * TWO_PI;
        s->m[0].forced = s->m[1].forced = true;
        slave_run_ms(s, 10, 0, 0, 0, 0); /* boot first: edges before the ISRs are enabled are lost */
        s->m[0].w_radps = w;
        s->m[1].w_radps = w * 0.97; /* not in phase with motor 0 */
        slave_run_ms(s, 30, w, w, 1, 10);
        /* stop within 10 ms (a physical deceleration: the adaptive x1/x2 decoder switches back
         * on the way down, as on the robot; an instant stop is not something a motor can do) */
        for (int k = 9; k >= 0; k--) {
            s->m[0].w_radps = w * k / 10.0;
            s->m[1].w_radps = 0.97 * w * k / 10.0;
            slave_run_ms(s, 1, 0, 0, 1, 0);
        }
        slave_run_ms(s, 5, 0, 0, 0, 0);
        slave_send(s, 0, 0, 0);
        slave_run_ms(s, 8, 0, 0, 0, 0); /* frame in (0.6 ms) + tick (1 ms) + status out (1.4 ms) */
        bool ok = s->last_status.counts[0] == s->m[0].a_edges && s->last_status.counts[1] == s->m[1].a_edges;
        if (print) {
            printf("    %7.0f edges/s per channel: longest RPM-loop period %.2f ms, counted %ld/%ld, true %ld/%ld %s\n", rates[i],
                   s->b.mark[0].gap_max * 1000.0 / F_HZ,
                   (long)s->last_status.counts[0], (long)s->last_status.counts[1], s->m[0].a_edges, s->m[1].a_edges,
                   ok ? "exact" : "MISSED");
        }
        avr_terminate(s->b.avr);
        free(s);
        if (!ok) {
            break;
        }
        best = rates[i];
    }
    return best;
}

/* ------------------------------------------------------------------------------------------ */
/* Master side: ADXRS450 model, fake or real slaves, host link                                 */

/* A harness stand-in for one slave: answers each setpoint frame with a status frame whose
 * counts advance at the wheel speeds given (x2 counts). */
typedef struct fake_slave {
    pil_uart_port_t port;  /* the master's USART to this slave */
    fw_link_t link;
    double counts[2];
    double speed_radps[2];
    double slip_extra[2];  /* extra rad/s on a wheel (slip) */
    uint64_t last_cycle;
    avr_t *master;
    unsigned setpoints;
    mn_msg_slave_setpoint_t last_sp;
} fake_slave_t;

static void fake_slave_byte(void *ctx, uint8_t byte)
{
    fake_slave_t *f = ctx;
    mn_proto_msg_t msg;
    if (fw_link_push(&f->link, byte, &msg) != MN_PROTO_MSG) {
        return;
    }
    if (msg.type == MN_MSG_SLAVE_SETPOINT_Q) {
        /* the fixed-point frame, kept in the float form the checks read */
        const mn_msg_slave_setpoint_q_t q = msg.u.setpoint_q;
        msg.u.setpoint.w_radps[0] = q.w_q8radps[0] / 256.0;
        msg.u.setpoint.w_radps[1] = q.w_q8radps[1] / 256.0;
        msg.u.setpoint.flags = q.flags;
        msg.type = MN_MSG_SLAVE_SETPOINT;
    }
    if (msg.type == MN_MSG_SLAVE_SETPOINT) {
        f->setpoints++;
        f->last_sp = msg.u.setpoint;
        uint8_t seq = msg.seq;
        double dt = (double)(f->master->cycle - f->last_cycle) / F_HZ;
        f->last_cycle = f->master->cycle;
        memset(&msg, 0, sizeof msg);
        msg.type = MN_MSG_SLAVE_STATUS;
        for (int k = 0; k < 2; k++) {
            double w = f->speed_radps[k] + f->slip_extra[k];
            f->counts[k] += w * dt / TWO_PI * 15.0 * 1024.0;
            msg.u.status.counts[k] = (int32_t)lround(f->counts[k]);
            msg.u.status.speed_radps[k] = w;
            msg.u.status.command[k] = f->speed_radps[k] / 52.9;
        }
        msg.u.status.ack_seq = seq;
        uint8_t fr[MN_PROTO_MAX_ENCODED];
        pil_uart_port_send(&f->port, fr, fw_link_encode(&f->link, &msg, fr, sizeof fr));
    }
}

typedef struct master_sim {
    board_t b;
    pil_adxrs450_t gyro;
    pil_uart_port_t host_port; /* the host's end of the master's host USART */
    fw_link_t host;
    mn_msg_telemetry_t tm;
    unsigned telemetry;
    mn_msg_ack_t ack;
    unsigned acks;
    uint32_t diag_addr;    /* data address of fw_diag */
    fake_slave_t fake[2];
} master_sim_t;

static void telemetry_byte(void *ctx, uint8_t byte)
{
    master_sim_t *m = ctx;
    mn_proto_msg_t msg;
    if (fw_link_push(&m->host, byte, &msg) == MN_PROTO_MSG) {
        if (msg.type == MN_MSG_MASTER_TELEMETRY) {
            m->tm = msg.u.telemetry;
            m->telemetry++;
        } else if (msg.type == MN_MSG_MASTER_ACK) {
            m->ack = msg.u.ack;
            m->acks++;
        }
    }
}

/* One uint16_t counter of the master's fw_diag, read from its RAM. */
static unsigned diag(const master_sim_t *m, size_t offset)
{
    const uint8_t *p = m->b.avr->data + m->diag_addr + offset;
    return (unsigned)(p[0] | (p[1] << 8));
}
#define DIAG(m, field) diag((m), offsetof(fw_diag_t, field))

/* The gyro's reading in deg/s, as the chip reports it (80 LSB per deg/s). */
static void gyro_set_dps(master_sim_t *m, double rate_dps)
{
    pil_adxrs450_set_rate(&m->gyro, (int16_t)lround(rate_dps * ADX_LSB_PER_DPS));
}

static void master_init_sim(master_sim_t *m, const char *elf, double gyro_dps)
{
    memset(m, 0, sizeof *m);
    board_load(&m->b, elf, "atmega2560", "master");
    if (pil_adxrs450_init(m->b.avr, &m->gyro, pin_of(HAL_MST_GYRO_CS_PORT, HAL_MST_GYRO_CS_BIT)) != 0 ||
        pil_uart_port_init(&m->host_port, m->b.avr, (char)('0' + HAL_MST_HOST_UART), telemetry_byte, m) != 0) {
        fprintf(stderr, "fwsim: cannot wire the gyro and the host link of %s\n", elf);
        exit(2);
    }
    gyro_set_dps(m, gyro_dps);
    watch_marker(&m->b, HAL_MST_MARK_PORT, HAL_MST_MARK_LOOP_BIT, 0);
    watch_marker(&m->b, HAL_MST_MARK_PORT, HAL_MST_MARK_ODOM_BIT, 1);
    watch_marker(&m->b, HAL_MST_MARK_PORT, HAL_MST_MARK_POSCTL_BIT, 2);
    fw_link_init(&m->host);
    uint32_t sz;
    uint32_t a = need_symbol(elf, "fw_diag", &sz);
    if (sz != sizeof(fw_diag_t)) {
        fprintf(stderr, "fwsim: fw_diag in %s is %u bytes, not %zu\n", elf, (unsigned)sz, sizeof(fw_diag_t));
        exit(2);
    }
    m->diag_addr = pil_elf_data_addr(a);
}

/* Fake slaves on the master's slave USARTs. */
static void master_fake_slaves(master_sim_t *m, double speed_radps)
{
    const int uart[2] = {HAL_MST_SLAVE0_UART, HAL_MST_SLAVE1_UART};
    for (int s = 0; s < 2; s++) {
        fake_slave_t *f = &m->fake[s];
        f->master = m->b.avr;
        f->speed_radps[0] = f->speed_radps[1] = speed_radps;
        fw_link_init(&f->link);
        if (pil_uart_port_init(&f->port, m->b.avr, (char)('0' + uart[s]), fake_slave_byte, f) != 0) {
            fprintf(stderr, "fwsim: the master has no USART%d\n", uart[s]);
            exit(2);
        }
    }
}

static void host_send(master_sim_t *m, mn_proto_msg_t *c)
{
    uint8_t f[MN_PROTO_MAX_ENCODED];
    pil_uart_port_send(&m->host_port, f, fw_link_encode(&m->host, c, f, sizeof f));
}

static void master_run_ms(master_sim_t *m, double ms)
{
    run_until(&m->b, m->b.avr->cycle + (uint64_t)(ms * F_HZ / 1000.0));
}

/* Run the bench master in 10 ms steps (at most 5 s) until its odometry mode (fw_bench_mode) is
 * MN_ODOM_SLIP_ID (in_slip_id) or is not. */
static void master_run_until_slip_id(master_sim_t *m, bool in_slip_id)
{
    for (int i = 0; i < 500 && (m->b.avr->data[m->b.tag_addr] == MN_ODOM_SLIP_ID) != in_slip_id; i++) {
        master_run_ms(m, 10);
    }
}

static void test_master_gyro(const char *dir)
{
    char elf[1024];
    snprintf(elf, sizeof elf, "%s/master.elf", dir);
    printf("master: ADXRS450 on SPI (30 deg/s), frames with bad parity rejected\n");
    master_sim_t *m = calloc(1, sizeof *m);
    master_init_sim(m, elf, 30.0);
    master_fake_slaves(m, 0.0);
    master_run_ms(m, 320); /* boot: ~9 ms of odometry set-up before the first tick */
    check(m->gyro.frames >= 25, "%u gyro frames in 320 ms (one per 10 ms tick)", m->gyro.frames);
    check(m->telemetry >= 5, "%u telemetry frames on USART0 in 320 ms (20 Hz)", m->telemetry);
    double want = 30.0 * M_PI / 180.0;
    check(fabs(m->tm.gyro_radps - want) < 0.5 / 80.0 * M_PI / 180.0 + 1e-6,
          "gyro rate in telemetry %.6f rad/s = 30 deg/s (%.6f) to one LSB", m->tm.gyro_radps, want);
    check(!(m->tm.flags & MN_TELEM_GYRO_FAULT) && DIAG(m, gyro_rejects) == 0 && DIAG(m, gyro_ok) >= 20,
          "no gyro fault, %u frames accepted, 0 rejected before corruption", DIAG(m, gyro_ok));
    check(m->fake[0].setpoints >= 25 && m->fake[1].setpoints >= 25, "setpoint frames to both slaves (%u, %u)",
          m->fake[0].setpoints, m->fake[1].setpoints);
    m->gyro.corrupt_next = 3;
    gyro_set_dps(m, 30.0); /* corrupted frames would read 30 deg/s +- 2^10 LSB = +-12.8 deg/s */
    bool fault_seen = false;
    double max_dev = 0;
    for (int i = 0; i < 30; i++) {
        master_run_ms(m, 10);
        if (m->tm.flags & MN_TELEM_GYRO_FAULT) {
            fault_seen = true;
        }
        double d = fabs(m->tm.gyro_radps - want);
        if (d > max_dev) {
            max_dev = d;
        }
    }
    check(m->gyro.corrupted_sent == 3, "3 frames corrupted on the wire");
    check(DIAG(m, gyro_rejects) == 3 && DIAG(m, gyro_parity) == 3,
          "master rejected exactly those 3 frames for parity (fw_diag.gyro_rejects = %u)", DIAG(m, gyro_rejects));
    check(fault_seen, "gyro fault bit reported in telemetry");
    check(max_dev < 1e-4, "no corrupted rate reached the telemetry (max deviation %.2e rad/s)", max_dev);
    check(!(m->tm.flags & MN_TELEM_GYRO_FAULT), "fault clears once good frames return");
    avr_terminate(m->b.avr);
    free(m);
}

/* Host commands and the master's defined behaviour on faults, with simulated slaves. */
static void host_cmd(master_sim_t *m, uint8_t type, uint8_t arg)
{
    mn_proto_msg_t c;
    memset(&c, 0, sizeof c);
    c.type = type;
    if (type == MN_MSG_HOST_START) {
        c.u.start.odom_mode = arg;
    } else if (type == MN_MSG_HOST_SET_WAYPOINTS) {
        c.u.waypoints.count = 3;
        c.u.waypoints.wp[0] = (mn_pose2d_t){1.0, 0.0, 0.0};
        c.u.waypoints.wp[1] = (mn_pose2d_t){1.0, 1.0, 0.0};
        c.u.waypoints.wp[2] = (mn_pose2d_t){0.0, 1.0, 1.5};
    }
    host_send(m, &c);
}

static void test_master_faults(const char *dir)
{
    char elf[1024];
    snprintf(elf, sizeof elf, "%s/master.elf", dir);
    printf("master: host commands, gyro failure, lost slave\n");
    master_sim_t *m = calloc(1, sizeof *m);
    master_init_sim(m, elf, 0.0);
    master_fake_slaves(m, 0.0);
    master_run_ms(m, 1100); /* boot + the 1 s start-up gyro calibration (test_master_gyro_cal) */
    host_cmd(m, MN_MSG_HOST_SET_WAYPOINTS, 0);
    host_cmd(m, MN_MSG_HOST_START, 7); /* no such odometry mode */
    master_run_ms(m, 30);
    check(m->acks == 2 && m->ack.acked_type == MN_MSG_HOST_START && m->ack.status == MN_ERR_RANGE,
          "START with odometry mode 7 refused (ack status %u)", m->ack.status);
    host_cmd(m, MN_MSG_HOST_START, MN_ODOM_SLIP_ID);
    master_run_ms(m, 100);
    check(m->acks == 3 && m->ack.status == MN_OK && m->tm.posctl_mode == MN_POSCTL_RUNNING && m->tm.target_index == 0,
          "3 waypoints + START acknowledged, controller running towards waypoint 0");
    bool moving = false;
    for (int w = 0; w < 4; w++) {
        moving |= fabs(m->tm.wheel_set_radps[w]) > 0.1;
    }
    check(moving && (m->fake[0].last_sp.flags & MN_SETPOINT_ENABLE), "wheel setpoints sent with ENABLE");

    /* gyro answers "error" (ST = 00) for 300 ms while the wheels report 0.5 m/s forward */
    const double w05 = 0.5 / 0.0762;
    for (int k = 0; k < 2; k++) {
        m->fake[k].speed_radps[0] = m->fake[k].speed_radps[1] = w05;
    }
    master_run_ms(m, 60);
    double x0 = m->tm.pose.x_m;
    unsigned rej0 = DIAG(m, gyro_rejects);
    m->gyro.invalid_data = 1;
    unsigned flagged = 0, frames = 0;
    for (int i = 0; i < 30; i++) {
        unsigned before = m->telemetry;
        master_run_ms(m, 10);
        if (m->telemetry != before && i >= 2) {
            frames++;
            flagged += (m->tm.flags & MN_TELEM_GYRO_FAULT) != 0;
        }
    }
    double x1 = m->tm.pose.x_m;
    check(frames >= 4 && flagged == frames, "GYRO_FAULT in every telemetry frame while the gyro reports errors (%u/%u)",
          flagged, frames);
    check(DIAG(m, gyro_rejects) - rej0 >= 28 && DIAG(m, gyro_parity) == 0,
          "each error frame rejected for its status, not parity (%u)", DIAG(m, gyro_rejects) - rej0);
    check(fabs((x1 - x0) - 0.15) < 0.03, "odometry goes on from the wheels: %.3f m in 0.3 s at 0.5 m/s", x1 - x0);
    m->gyro.invalid_data = 0;
    master_run_ms(m, 150); /* the flag is latched until a telemetry frame (50 ms, 7 ms on the wire) */
    check(!(m->tm.flags & MN_TELEM_GYRO_FAULT), "gyro fault clears when valid frames return (flags 0x%02x, bad run %u)",
          m->tm.flags, DIAG(m, gyro_bad_run));

    /* slave 1 goes silent */
    m->fake[1].port.silenced = 1;
    uint64_t cut_at = m->b.avr->cycle;
    uint64_t timeout_at = 0, brake_at = 0;
    for (int i = 0; i < 150 && !(timeout_at && brake_at); i++) {
        master_run_ms(m, 1);
        if (!timeout_at && (m->tm.flags & MN_TELEM_SLAVE_TIMEOUT)) {
            timeout_at = m->b.avr->cycle;
        }
        if (!brake_at && (m->fake[0].last_sp.flags & MN_SETPOINT_BRAKE)) {
            brake_at = m->b.avr->cycle;
        }
    }
    master_run_ms(m, 30);
    double brake_ms = brake_at ? (double)(brake_at - cut_at) * 1000.0 / F_HZ : -1.0;
    check(brake_at && brake_ms < 50.0, "remaining slave commanded to BRAKE %.0f ms after slave 1 went silent (< 50 ms)",
          brake_ms);
    check(timeout_at && DIAG(m, slave_timeouts[1]) == 1 && DIAG(m, slave_timeouts[0]) == 0,
          "SLAVE_TIMEOUT in the telemetry %.0f ms after (50 ms telemetry period), slave 1 lost once",
          timeout_at ? (double)(timeout_at - cut_at) * 1000.0 / F_HZ : -1.0);
    check(m->tm.posctl_mode == MN_POSCTL_IDLE && (m->fake[0].last_sp.flags & MN_SETPOINT_BRAKE) &&
              m->fake[0].last_sp.w_radps[0] == 0 && m->fake[0].last_sp.w_radps[1] == 0,
          "path stopped, the remaining slave gets BRAKE and zero setpoints");

    /* the link returns within 0.5 s (MST_SLAVE_RESUME_TICKS): the paused route resumes from the
     * current pose, both slaves get ENABLE again */
    check(DIAG(m, route_pauses) == 1 && DIAG(m, route_resumes) == 0, "route paused once, not resumed while silent");
    m->fake[1].port.silenced = 0;
    master_run_ms(m, 100);
    check(DIAG(m, route_resumes) == 1 && m->tm.posctl_mode == MN_POSCTL_RUNNING &&
              (m->fake[0].last_sp.flags & MN_SETPOINT_ENABLE) && (m->fake[1].last_sp.flags & MN_SETPOINT_ENABLE),
          "slave 1 back within 0.5 s: route resumed (%u), running, ENABLE to both", DIAG(m, route_resumes));
    /* silent for longer than 0.5 s: the route is abandoned, not resumed when the slave returns */
    m->fake[1].port.silenced = 1;
    master_run_ms(m, 700);
    m->fake[1].port.silenced = 0;
    master_run_ms(m, 200);
    check(DIAG(m, route_pauses) == 2 && DIAG(m, route_resumes) == 1 && m->tm.posctl_mode == MN_POSCTL_IDLE &&
              (m->fake[0].last_sp.flags & MN_SETPOINT_BRAKE),
          "silent 0.7 s: route abandoned (pauses %u, resumes %u), the slaves stay braked", DIAG(m, route_pauses),
          DIAG(m, route_resumes));

    /* a host frame with a bad CRC is rejected and not acknowledged */
    unsigned acks = m->acks, rej = DIAG(m, host_rejects);
    mn_proto_msg_t c;
    memset(&c, 0, sizeof c);
    c.type = MN_MSG_HOST_STOP;
    uint8_t f[MN_PROTO_MAX_ENCODED];
    uint8_t n = fw_link_encode(&m->host, &c, f, sizeof f);
    f[1] ^= 0x40;
    pil_uart_port_send(&m->host_port, f, n);
    master_run_ms(m, 30);
    check(m->acks == acks && DIAG(m, host_rejects) == rej + 1, "corrupted host frame rejected, not acknowledged");
    host_cmd(m, MN_MSG_HOST_STOP, 0);
    master_run_ms(m, 30);
    check(m->acks == acks + 1 && m->ack.acked_type == MN_MSG_HOST_STOP && m->ack.status == MN_OK, "STOP acknowledged");
    avr_terminate(m->b.avr);
    free(m);
}

/* Start-up gyro bias calibration: a constant 0.6 deg/s at rest is averaged over 100 accepted
 * readings (MST_GYRO_CAL_S = 1 s) and subtracted; START is refused until then; a wheel that turns
 * restarts the average, a rejected gyro frame is dropped and counted (master_faults.h). */
static void test_master_gyro_cal(const char *dir)
{
    char elf[1024];
    snprintf(elf, sizeof elf, "%s/master.elf", dir);
    printf("master: start-up gyro bias calibration (0.6 deg/s at rest)\n");
    master_sim_t *m = calloc(1, sizeof *m);
    master_init_sim(m, elf, 0.6); /* 48 LSB of 1/80 deg/s: exact on the wire */
    master_fake_slaves(m, 0.0);
    const double bias = 0.6 * M_PI / 180.0;
    master_run_ms(m, 100);
    mn_proto_msg_t c;
    memset(&c, 0, sizeof c);
    c.type = MN_MSG_HOST_SET_GOAL;
    c.u.set_goal.goal = (mn_pose2d_t){0.5, 0.0, 0.0};
    host_send(m, &c);
    host_cmd(m, MN_MSG_HOST_START, MN_ODOM_SLIP_ID);
    master_run_ms(m, 60);
    check(m->acks == 2 && m->ack.acked_type == MN_MSG_HOST_START && m->ack.status == MN_ERR_STATE,
          "START during the calibration refused (ack status %u = MN_ERR_STATE)", m->ack.status);
    /* the master keeps rates in 2^-16 rad/s (mecanav/fixed.h): within one LSB of the truth */
    check((m->tm.flags & MN_TELEM_GYRO_CAL) && fabs(m->tm.gyro_radps - bias) < 1.0 / 65536.0,
          "telemetry flags the calibration (0x%02x); the rate is not corrected yet (%.6f rad/s)", m->tm.flags,
          m->tm.gyro_radps);
    /* t = 300 ms: one wheel turns for 50 ms (counts change) -> restart */
    master_run_ms(m, 140);
    m->fake[0].speed_radps[0] = 1.0;
    master_run_ms(m, 50);
    m->fake[0].speed_radps[0] = 0.0;
    unsigned r_move = DIAG(m, gyro_cal_restarts);
    /* t = 600 ms: two gyro frames with bad parity -> dropped, not a restart */
    master_run_ms(m, 250);
    m->gyro.corrupt_next = 2;
    master_run_ms(m, 30);
    unsigned r_total = DIAG(m, gyro_cal_restarts);
    check(r_move == 1 && r_total == 1, "calibration restarted once by the moving wheel, not by the 2 bad frames (%u, %u)",
          r_move, r_total);
    /* the restart was at ~0.35 s: 100 accepted readings + 2 dropped take 1.02 s: not done at
     * 1.30 s, done by 1.45 s */
    master_run_ms(m, 1300 - 630);
    check(DIAG(m, gyro_cal_samples) == 0 && (m->tm.flags & MN_TELEM_GYRO_CAL),
          "1.30 s: not done yet (a restart begins a whole new second)");
    master_run_ms(m, 150);
    double b_diag = (int16_t)DIAG(m, gyro_bias) * 1e-5;
    check(DIAG(m, gyro_cal_samples) == 100 && DIAG(m, gyro_cal_dropped) == 2 && fabs(b_diag - bias) <= 0.6e-5,
          "1.45 s: done, %u samples, %u dropped, bias %.5f rad/s (0.6 deg/s = %.5f)", DIAG(m, gyro_cal_samples),
          DIAG(m, gyro_cal_dropped), b_diag, bias);
    master_run_ms(m, 200);
    check(!(m->tm.flags & MN_TELEM_GYRO_CAL) && fabs(m->tm.gyro_radps) < 1.0 / 65536.0,
          "calibration flag clear, corrected rate at rest %.2e rad/s", m->tm.gyro_radps);
    /* 1.1 s of the uncorrected 0.6 deg/s would have turned the estimate by 0.012 rad */
    check(fabs(m->tm.pose.theta_rad) < 1e-4 && fabs(m->tm.pose.x_m) < 1e-6,
          "odometry restarted at the origin when the calibration ended (heading %.2e rad)", m->tm.pose.theta_rad);
    unsigned acks = m->acks;
    host_cmd(m, MN_MSG_HOST_START, MN_ODOM_SLIP_ID);
    master_run_ms(m, 60);
    check(m->acks == acks + 1 && m->ack.status == MN_OK && m->tm.posctl_mode == MN_POSCTL_RUNNING,
          "START accepted after the calibration (ack %u)", m->ack.status);
    /* HOST_SET_LIMITS: a zero speed limit refused by the core's check, a valid set accepted */
    mn_proto_msg_t lim;
    memset(&lim, 0, sizeof lim);
    lim.type = MN_MSG_HOST_SET_LIMITS;
    lim.u.limits = (mn_msg_set_limits_t){0.0f, 1.0f, 2.0f, 4.0f};
    host_send(m, &lim);
    master_run_ms(m, 30);
    check(m->acks == acks + 2 && m->ack.acked_type == MN_MSG_HOST_SET_LIMITS && m->ack.status == MN_ERR_RANGE,
          "SET_LIMITS with v_max 0 refused (ack %u = MN_ERR_RANGE)", m->ack.status);
    lim.u.limits.vmax_mps = 0.3f;
    host_send(m, &lim);
    master_run_ms(m, 30);
    check(m->acks == acks + 3 && m->ack.status == MN_OK && m->tm.posctl_mode == MN_POSCTL_RUNNING,
          "SET_LIMITS (0.3 m/s) accepted while running (ack %u)", m->ack.status);
    gyro_set_dps(m, 10.6);
    master_run_ms(m, 120); /* the answer comes a frame later; telemetry every 50 ms */
    check(fabs(m->tm.gyro_radps - 10.0 * M_PI / 180.0) < 0.5 / 80.0 * M_PI / 180.0,
          "the bias is subtracted from later readings: 10.6 deg/s read as %.4f deg/s", m->tm.gyro_radps * 180.0 / M_PI);
    avr_terminate(m->b.avr);
    free(m);
}

/* Master + two real slaves with motors, UARTs bridged; host sends a goal. */
static void test_master_slaves(const char *dir)
{
    char melf[1024], selfp[1024];
    snprintf(melf, sizeof melf, "%s/master.elf", dir);
    snprintf(selfp, sizeof selfp, "%s/slave.elf", dir);
    printf("master + 2 slaves: protocol over bridged UARTs, goal 1 m forward from the host\n");
    master_sim_t *m = calloc(1, sizeof *m);
    slave_sim_t *s[2];
    master_init_sim(m, melf, 0.0);
    pil_uart_link_t link[2];
    const int uart[2] = {HAL_MST_SLAVE0_UART, HAL_MST_SLAVE1_UART};
    for (int k = 0; k < 2; k++) {
        s[k] = calloc(1, sizeof *s[k]);
        slave_init(s[k], selfp, k ? "slave1" : "slave0", false);
        s[k]->step_cycles = 16;
        /* master USARTk+1 <-> slave USART0 */
        if (pil_uart_link_init(&link[k], s[k]->b.name, m->b.avr, (char)('0' + uart[k]), s[k]->b.avr,
                               (char)('0' + HAL_SLV_UART), 1u + (uint64_t)k) != 0) {
            fprintf(stderr, "fwsim: cannot wire the master to %s\n", s[k]->b.name);
            exit(2);
        }
    }
    board_t *boards[3] = {&m->b, &s[0]->b, &s[1]->b};
    double t_ms = 0;
    bool goal_sent = false;
    double x_max = 0;
    unsigned tm_running = 0;
    double sp_err_max = 0;
    double harness_load = -1;
    while (t_ms < 4500) {
        t_ms += 1;
        uint64_t until = (uint64_t)(t_ms * F_HZ / 1000.0);
        /* lockstep at 1 ms granularity with byte-level timers inside each board */
        for (int k = 0; k < 3; k++) {
            run_until(boards[k], until);
        }
        if (t_ms == 3000) {
            acc_start(&m->b);
        } else if (t_ms == 4000) {
            harness_load = load_pct(&m->b);
        }
        if (!goal_sent && t_ms >= 1100) { /* after the 1 s start-up gyro calibration */
            mn_proto_msg_t c;
            memset(&c, 0, sizeof c);
            c.type = MN_MSG_HOST_SET_GOAL;
            c.u.set_goal.goal = (mn_pose2d_t){1.0, 0.0, 0.0};
            host_send(m, &c);
            c.type = MN_MSG_HOST_START;
            c.u.start.odom_mode = MN_ODOM_SLIP_ID;
            host_send(m, &c);
            goal_sent = true;
        }
        if (m->tm.posctl_mode == 1) {
            tm_running++;
        }
        if (m->tm.pose.x_m > x_max) {
            x_max = m->tm.pose.x_m;
        }
        if (t_ms > 1600 && t_ms < 2200 && m->tm.posctl_mode == 1) {
            for (int w = 0; w < 4; w++) {
                double e = fabs(m->tm.wheel_meas_radps[w] - m->tm.wheel_set_radps[w]);
                if (e > sp_err_max) {
                    sp_err_max = e;
                }
            }
        }
    }
    check(m->telemetry >= 85, "%u telemetry frames in 4.5 s (20 Hz)", m->telemetry);
    check(m->acks == 2 && m->ack.status == MN_OK, "host commands SET_GOAL and START acknowledged (%u acks, last status %u)",
          m->acks, m->ack.status);
    check(DIAG(m, slave_timeouts[0]) == 0 && DIAG(m, slave_timeouts[1]) == 0 && DIAG(m, slave_rejects[0]) == 0 &&
              DIAG(m, slave_rejects[1]) == 0,
          "no lost slave, no rejected frame (status frames %u + %u; timeouts %u %u, rejects %u %u)", DIAG(m, slave_status[0]),
          DIAG(m, slave_status[1]), DIAG(m, slave_timeouts[0]), DIAG(m, slave_timeouts[1]), DIAG(m, slave_rejects[0]),
          DIAG(m, slave_rejects[1]));
    check(tm_running > 0 && x_max > 0.5, "robot moved under the position loop (x max %.3f m)", x_max);
    check(fabs(m->tm.pose.x_m - 1.0) < 0.03 && fabs(m->tm.pose.y_m) < 0.03,
          "odometry from the slaves' counts ends at (%.3f, %.3f) m, goal (1, 0) within 3 cm", m->tm.pose.x_m,
          m->tm.pose.y_m);
    check(m->tm.posctl_mode == 2, "position controller reports arrived (mode %u)", m->tm.posctl_mode);
    check(sp_err_max < 3.0, "slaves track the master's wheel setpoints (max |error| %.2f rad/s while cruising)",
          sp_err_max);
    double self_load = DIAG(m, load_permille) / 10.0;
    check(fabs(self_load - harness_load) < 2.0 && DIAG(m, overruns) == 0,
          "master's own CPU-load figure %.1f %% agrees with the harness's count of idle cycles %.1f %%, 0 overruns",
          self_load, harness_load);
    for (int k = 0; k < 2; k++) {
        avr_terminate(s[k]->b.avr);
        free(s[k]);
    }
    avr_terminate(m->b.avr);
    free(m);
}

/* ------------------------------------------------------------------------------------------ */
/* Cycles                                                                                      */

typedef struct prof_row {
    int k;
    uint64_t cyc;
} prof_row_t;

static int row_cmp(const void *a, const void *b)
{
    const prof_row_t *x = a, *y = b;
    return x->cyc < y->cyc ? 1 : x->cyc > y->cyc ? -1 : 0;
}

/* Print the heaviest functions inside marker m's pulses, per pulse; also into the JSON file. */
static void profile_print(const profile_t *p, int m, const char *title, FILE *json, int top)
{
    prof_row_t rows[MAX_SYMS];
    int n = 0;
    uint64_t total = 0;
    for (int k = 0; k < p->nsym; k++) {
        if (p->cycles[m][k]) {
            rows[n].k = k;
            rows[n].cyc = p->cycles[m][k];
            total += rows[n].cyc;
            n++;
        }
    }
    qsort(rows, (size_t)n, sizeof rows[0], row_cmp);
    double np = p->pulses[m] ? (double)p->pulses[m] : 1;
    printf("  profile of %s (%.0f cycles per call, self time):\n", title, total / np);
    fprintf(json, "    \"%s\": {\"cycles_per_call\": %.0f, \"functions\": [", title, total / np);
    for (int i = 0; i < n && i < top; i++) {
        const prof_sym_t *s = &p->sym[rows[i].k];
        double cyc = rows[i].cyc / np, calls = p->calls[m][rows[i].k] / np;
        printf("    %-28s %8.0f cycles %6.1f calls\n", s->name, cyc, calls);
        fprintf(json, "%s{\"name\": \"%s\", \"cycles\": %.0f, \"calls\": %.1f}", i ? ", " : "", s->name, cyc, calls);
    }
    fprintf(json, "]}");
}

static int do_cycles(const char *dir, const char *out)
{
    char selfp[1024], belf[1024];
    snprintf(selfp, sizeof selfp, "%s/slave.elf", dir);
    snprintf(belf, sizeof belf, "%s/master-bench.elf", dir);
    const double v_mps = 2.0, r_m = 0.0762;
    const double w_wheel = v_mps / r_m; /* 26.25 rad/s */
    const double edge_rate = w_wheel / TWO_PI * 15.0 * 1024.0;

    /* slave at 2 m/s, both motors */
    slave_sim_t *s = calloc(1, sizeof *s);
    slave_init(s, selfp, "slave", true);
    slave_run_ms(s, 600, w_wheel, w_wheel, 1, 10);
    acc_start(&s->b);
    profile_t *sprof = profile_load(selfp);
    s->b.prof = sprof;
    slave_run_ms(s, 300, w_wheel, w_wheel, 1, 10);
    s->b.prof = NULL;
    double rpm_mean = mark_mean(&s->b, 0);
    /* one PID step: mn_pidq_step and the integer multiply helpers it calls, from the profile */
    double pid_mean = 0;
    for (int k = 0; k < sprof->nsym; k++) {
        const char *n = sprof->sym[k].name;
        if (!strcmp(n, "mn_pidq_step") || !strncmp(n, "__mul", 5)) {
            pid_mean += (double)sprof->cycles[0][k];
        }
    }
    pid_mean /= 2.0 * (double)(sprof->pulses[0] ? sprof->pulses[0] : 1);
    double rpm_raw = s->b.mark[0].n ? (double)s->b.mark[0].sum_raw / (double)s->b.mark[0].n : 0;
    uint64_t enc_n = s->b.isr_n[1] + s->b.isr_n[2]; /* INT0_vect = 1, INT1_vect = 2 */
    double isr_mean = enc_n ? (double)(s->b.isr_sum[1] + s->b.isr_sum[2]) / (double)enc_n : 0;
    uint64_t isr_max = s->b.isr_max[1] > s->b.isr_max[2] ? s->b.isr_max[1] : s->b.isr_max[2];
    double slave_load = load_pct(&s->b);
    slave_run_ms(s, 1000, w_wheel, w_wheel, 1, 10); /* a full second for the firmware's own figure */
    double slave_self = slave_diag(s, selfp, offsetof(fw_slave_diag_t, load_permille)) / 10.0;
    unsigned slave_overruns = slave_diag(s, selfp, offsetof(fw_slave_diag_t, overruns));
    double isr_rate = (double)enc_n / 0.3;
    uint64_t rpm_max = s->b.mark[0].max;
    avr_terminate(s->b.avr);
    free(s);

    /* the same at x1 decoding (slave-x1.elf: rising edges of A only) */
    char x1elf[1100];
    snprintf(x1elf, sizeof x1elf, "%s/slave-x1.elf", dir);
    s = calloc(1, sizeof *s);
    slave_init(s, x1elf, "slave-x1", true);
    slave_run_ms(s, 600, w_wheel, w_wheel, 1, 10);
    acc_start(&s->b);
    slave_run_ms(s, 300, w_wheel, w_wheel, 1, 10);
    double x1_load = load_pct(&s->b);
    double x1_isr_rate = (double)(s->b.isr_n[1] + s->b.isr_n[2]) / 0.3;
    double x1_speed_err = fabs(s->m[0].w_radps - w_wheel);
    avr_terminate(s->b.avr);
    free(s);

    double rates[] = {50e3, 64e3, 72e3, 80e3, 90e3, 100e3, 110e3, 120e3, 140e3, 160e3, 180e3, 200e3};
    printf("encoder edge-rate sweep (both motors, RPM loop and link running):\n");
    double limit = slave_edge_limit(selfp, rates, (int)(sizeof rates / sizeof rates[0]), true);

    /* master (bench build: goal far ahead, odometry mode rotated every 100 ticks), fake slaves
     * at 2 m/s with wheel FL slipping +15 % half of the time, gyro at 0 deg/s */
    master_sim_t *m = calloc(1, sizeof *m);
    master_init_sim(m, belf, 0.0);
    master_fake_slaves(m, w_wheel);
    m->b.tag_addr = pil_elf_data_addr(need_symbol(belf, "fw_bench_mode", NULL));
    master_run_ms(m, 500);
    acc_start(&m->b);
    for (int i = 0; i < 80; i++) {
        m->fake[0].slip_extra[0] = (i % 10) < 5 ? 0.15 * w_wheel : 0;
        master_run_ms(m, 50);
    }
    double master_load = load_pct(&m->b);
    double master_self = DIAG(m, load_permille) / 10.0;
    const char *names[4] = {"MN_ODOM_WHEELS", "MN_ODOM_LSQ_GYRO", "MN_ODOM_PAPER_TRIPLET", "MN_ODOM_SLIP_ID"};
    double pl_mean[4], pl_max[4], odo_mean[4], odo_max[4];
    for (int k = 0; k < 4; k++) {
        mark_stat_t *ms = &m->b.mark[0];
        pl_mean[k] = ms->tag_n[k] ? (double)ms->tag_sum[k] / (double)ms->tag_n[k] : 0;
        pl_max[k] = (double)ms->tag_max[k];
        mark_stat_t *mo = &m->b.mark[1];
        odo_mean[k] = mo->tag_n[k] ? (double)mo->tag_sum[k] / (double)mo->tag_n[k] : 0;
        odo_max[k] = (double)mo->tag_max[k];
    }
    double posctl_mean = mark_mean(&m->b, 2);
    const uint64_t posctl_max = m->b.mark[2].max;
    unsigned overruns = DIAG(m, overruns);
    /* profile one second of MN_ODOM_SLIP_ID */
    master_run_until_slip_id(m, true);
    master_run_ms(m, 20);
    profile_t *mprof = profile_load(belf);
    m->b.prof = mprof;
    for (int i = 0; i < 16; i++) {
        m->fake[0].slip_extra[0] = (i % 10) < 5 ? 0.15 * w_wheel : 0;
        master_run_ms(m, 50);
    }
    m->b.prof = NULL;
    if (mprof->pc_cycles) {
        /* per instruction address, cycles per position loop (for avr-objdump -d): a tool for
         * finding the hot spots, not part of build/cycles.json */
        FILE *pf = fopen(getenv("FWSIM_PC_PROFILE"), "w");
        double np = mprof->pulses[0] ? (double)mprof->pulses[0] : 1;
        for (uint32_t a = 0; pf && a < (1u << 18); a++) {
            if (mprof->pc_cycles[a]) {
                fprintf(pf, "%x %.1f\n", a, (double)mprof->pc_cycles[a] / np);
            }
        }
        if (pf) {
            fclose(pf);
        }
    }
    /* the next MN_ODOM_SLIP_ID second again, FR (the other diagonal pair) slipping +12 % with FL:
     * both pairs name a wheel on those ticks (two decisions, two corrections and the comparison
     * of the two slips). Reported beside the figures above, not instead of them. */
    master_run_until_slip_id(m, false);
    master_run_until_slip_id(m, true);
    mark_stat_t *ms3 = &m->b.mark[0];
    const uint64_t two_n0 = ms3->tag_n[3], two_sum0 = ms3->tag_sum[3];
    ms3->tag_max[3] = 0;
    for (int i = 0; i < 18; i++) {
        const bool slip = (i % 10) < 5;
        m->fake[0].slip_extra[0] = slip ? 0.15 * w_wheel : 0;
        m->fake[0].slip_extra[1] = slip ? 0.12 * w_wheel : 0;
        master_run_ms(m, 50);
    }
    m->fake[0].slip_extra[1] = 0;
    const uint64_t two_n = ms3->tag_n[3] - two_n0;
    const double two_mean = two_n ? (double)(ms3->tag_sum[3] - two_sum0) / (double)two_n : 0;
    const double two_max = (double)ms3->tag_max[3];
    avr_terminate(m->b.avr);
    free(m);

    char pout[1100];
    snprintf(pout, sizeof pout, "%.*s_profile.json", (int)(strlen(out) > 5 ? strlen(out) - 5 : strlen(out)), out);
    FILE *pj = fopen(pout, "w");
    if (!pj) {
        perror(pout);
        return 2;
    }
    printf("where the cycles go (simavr flat profile, per call of the marked code, interrupts excluded):\n");
    fprintf(pj, "{\n  \"note\": \"self cycles and calls per marked iteration, interrupt handlers excluded\",\n  \"slave\": {\n");
    profile_print(sprof, 0, "rpm_loop", pj, 12);
    fprintf(pj, ",\n");
    profile_print(sprof, 1, "link_service", pj, 12);
    fprintf(pj, "\n  },\n  \"master_slip_id\": {\n");
    profile_print(mprof, 0, "position_loop", pj, 16);
    fprintf(pj, ",\n");
    profile_print(mprof, 1, "mn_odom_update", pj, 16);
    fprintf(pj, ",\n");
    profile_print(mprof, 2, "mn_posctl_step", pj, 16);
    fprintf(pj, "\n  }\n}\n");
    fclose(pj);
    printf("wrote %s\n", pout);

    FILE *f = fopen(out, "w");
    if (!f) {
        perror(out);
        return 2;
    }
    fprintf(f, "{\n  \"conditions\": {\"speed_mps\": %.2f, \"wheel_radps\": %.3f, \"encoder_edges_per_s_per_channel\": %.0f,"
               " \"f_cpu_hz\": 16000000, \"simulator\": \"simavr 1.6\", \"isr_cycles_include_4_cycle_response\": true},\n",
            v_mps, w_wheel, edge_rate);
    fprintf(f, "  \"position_loop_cycles\": {");
    for (int k = 0; k < 4; k++) {
        fprintf(f, "%s\"%s\": %.0f", k ? ", " : "", names[k], pl_mean[k]);
    }
    fprintf(f, "},\n  \"position_loop_cycles_max\": {");
    for (int k = 0; k < 4; k++) {
        fprintf(f, "%s\"%s\": %.0f", k ? ", " : "", names[k], pl_max[k]);
    }
    fprintf(f, "},\n");
    fprintf(f, "  \"odometry_update_cycles\": {");
    for (int k = 0; k < 4; k++) {
        fprintf(f, "%s\"%s\": %.0f", k ? ", " : "", names[k], odo_mean[k]);
    }
    fprintf(f, "},\n  \"position_loop_cycles_slip_id_two_pairs\": {\"mean\": %.0f, \"max\": %.0f, \"ticks\": %llu},\n",
            two_mean, two_max, (unsigned long long)two_n);
    fprintf(f, "  \"posctl_step_cycles\": %.0f,\n  \"posctl_step_cycles_max\": %llu,\n", posctl_mean,
            (unsigned long long)posctl_max);
    fprintf(f, "  \"odometry_update_cycles_max\": {");
    for (int k = 0; k < 4; k++) {
        fprintf(f, "%s\"%s\": %.0f", k ? ", " : "", names[k], odo_max[k]);
    }
    fprintf(f, "},\n");
    fprintf(f, "  \"rpm_loop_cycles_with_interrupts\": %.0f,\n", rpm_raw);
    fprintf(f, "  \"pid_step_cycles\": %.0f,\n", pid_mean);
    fprintf(f, "  \"rpm_loop_cycles\": %.0f,\n  \"rpm_loop_cycles_max\": %llu,\n", rpm_mean, (unsigned long long)rpm_max);
    fprintf(f, "  \"encoder_isr_cycles\": %.1f,\n  \"encoder_isr_cycles_max\": %llu,\n  \"encoder_isr_per_s\": %.0f,\n",
            isr_mean, (unsigned long long)isr_max, isr_rate);
    fprintf(f, "  \"encoder_max_edges_per_s_per_channel\": %.0f,\n", limit);
    fprintf(f, "  \"master_cpu_load_pct\": %.2f,\n  \"slave_cpu_load_pct\": %.2f,\n", master_load, slave_load);
    fprintf(f, "  \"master_overruns\": %u,\n  \"slave_overruns\": %u,\n", overruns, slave_overruns);
    fprintf(f, "  \"master_cpu_load_pct_self_reported\": %.1f,\n  \"slave_cpu_load_pct_self_reported\": %.1f,\n",
            master_self, slave_self);
    fprintf(f, "  \"slave_x1_cpu_load_pct\": %.2f,\n  \"slave_x1_encoder_isr_per_s\": %.0f,\n", x1_load, x1_isr_rate);
    fprintf(f, "  \"goals\": {\"position_loop_slip_id_max_cycles\": 10000, \"rpm_loop_max_cycles\": 2000, \"cpu_load_max_pct\": 50}\n}\n");
    fclose(f);
    printf("cycles (simavr, 16 MHz, robot at %.1f m/s = %.0f encoder edges/s per channel):\n", v_mps, edge_rate);
    for (int k = 0; k < 4; k++) {
        printf("  position loop %-22s mean %6.0f  max %6.0f cycles (odometry %6.0f)%s\n", names[k], pl_mean[k], pl_max[k], odo_mean[k],
               k == 3 ? (pl_mean[k] <= 10000 ? "  (goal <= 10000: met)" : "  (goal <= 10000: NOT met)") : "");
    }
    printf("  position loop MN_ODOM_SLIP_ID with FL and FR slipping (both pairs name a wheel): mean %6.0f  max %6.0f cycles\n",
           two_mean, two_max);
    printf("  position controller step       mean %6.0f cycles\n", posctl_mean);
    printf("  RPM loop, both motors          mean %6.0f  max %6llu cycles  (goal <= 2000: %s); %.0f with encoder ISRs inside\n",
           rpm_mean, (unsigned long long)rpm_max, rpm_mean <= 2000 ? "met" : "NOT met", rpm_raw);
    printf("  core mn_pidq_step (one motor)  mean %6.0f cycles (profile: self + multiply helpers)\n", pid_mean);
    printf("  encoder ISR                    mean %6.1f  max %6llu cycles, %.0f ISR/s\n", isr_mean,
           (unsigned long long)isr_max, isr_rate);
    printf("  encoder limit                  %.0f edges/s per channel, both motors (2 m/s needs %.0f)\n", limit, edge_rate);
    printf("  CPU load master %.1f %%, slave %.1f %%  (goal <= 50 %%); the firmware's own figures: %.1f %%, %.1f %%\n",
           master_load, slave_load, master_self, slave_self);
    printf("  overruns: master %u, slave %u (in the measured runs)\n", overruns, slave_overruns);
    printf("  slave with x1 decoding: CPU load %.1f %%, %.0f ISR/s, speed error at 2 m/s %.3f rad/s\n", x1_load,
           x1_isr_rate, x1_speed_err);
    printf("wrote %s\n", out);
    return 0;
}

int main(int argc, char **argv)
{
    if (argc < 3) {
        fprintf(stderr, "usage: fwsim test BUILD_DIR | fwsim cycles BUILD_DIR OUT.json\n");
        return 2;
    }
    g_verbose = getenv("FWSIM_VERBOSE") != NULL;
    pil_chip_logger(g_verbose);
    if (strcmp(argv[1], "test") == 0) {
        const char *only = argc > 3 ? argv[3] : "";
        if (!*only || !strcmp(only, "slave")) {
            test_slave_rpm(argv[2]);
            test_slave_rpm_q(argv[2]);
            test_slave_dither(argv[2]);
        }
        if (!*only || !strcmp(only, "gyro")) {
            test_master_gyro(argv[2]);
        }
        if (!*only || !strcmp(only, "gyrocal")) {
            test_master_gyro_cal(argv[2]);
        }
        if (!*only || !strcmp(only, "faults")) {
            test_master_faults(argv[2]);
        }
        if (!*only || !strcmp(only, "link")) {
            test_master_slaves(argv[2]);
        }
        printf("firmware tests: %s (%d failure%s)\n", g_failures ? "FAILED" : "passed", g_failures,
               g_failures == 1 ? "" : "s");
        return g_failures ? 1 : 0;
    }
    if (strcmp(argv[1], "cycles") == 0 && argc >= 4) {
        return do_cycles(argv[2], argv[3]);
    }
    fprintf(stderr, "fwsim: unknown command %s\n", argv[1]);
    return 2;
}
