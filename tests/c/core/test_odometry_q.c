/* Fixed-point odometry twin (mecanav/odometry_q.h): differential against the float module
 * (odometry.h, double on the host) on the same inputs in every mode, and independent derivations
 * (closed-form arc, pure spin, heading wrap, one hour of gyro integration), bad input.
 *
 * Tolerances come from the twin's LSBs (docs/derivations/odometry_q.md section 3):
 *   - cos/sin of the heading: Q14, within 1 LSB of the exact values (test_fixed); the step's
 *     rotation u = R(theta) [a -b; b a] e_x is rounded to Q14 (0.5 LSB) from a, b quantised to
 *     Q16 (|c| da + |s| db <= 2 2^-16 = 0.5 LSB Q14): |du| <= (1 + 0.25 + 0.5 + 0.5) 2^-14 per
 *     component, so a step (dx, dy) moves each coordinate by at most U_ERR (|dx| + |dy|) wrong,
 *     U_ERR = 2.25 2^-14 (1.4e-4). Everything else is integrated with its remainder: the
 *     displacement's 2^-16 m quantum does not accumulate, the Q30 sum is exact, the final
 *     reading floors to 2^-16 m; POS_LSB_SLACK = 4 2^-16 m covers those.
 *   - heading: the binary angle sums gyro * K_gyro (or the wheel rotation * K_omega) with its
 *     remainder, exact but for the 1-bam floor; K is quantised to 2^-16 bam per unit, so
 *     |error| <= 1 bam + 2^-17 bam * sum |units|.
 * Over the 2,500-tick drive below (about 34 m) the pose bound is ~8 mm; what is measured is
 * printed (~0.3 mm, 1e-7 rad).
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <string.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <cmocka.h>

#include "mecanav/odometry_q.h"
#include "diff_harness.h"
#include "est_near.h"

#define LX 0.22
#define LY 0.25
#define RAD 0.0762
#define DT 0.01
#define RAD_PER_COUNT (2.0 * EST_PI / (512.0 * 4.0 * 15.0))
#define BAM_RAD (2.0 * EST_PI / 4294967296.0)
#define U_ERR (2.25 / 16384.0)
#define POS_LSB_SLACK (4.0 / 65536.0)

static void setup_kin(mn_kinematics_t *kin)
{
    assert_int_equal(mn_kin_init_mecanum(kin, LX, LY, RAD), MN_OK);
}

static void make_cfg(mn_odom_config_t *cfg, uint8_t mode)
{
    assert_int_equal(mn_odom_config_default(cfg), MN_OK);
    cfg->mode = mode;
}

/* A twin on the reference robot (kin, which it keeps a pointer to) in mode, from zero counts at
 * the pose (x, y, theta). */
static void twin_at(mn_odomq_t *q, mn_kinematics_t *kin, uint8_t mode, double x, double y, double theta)
{
    setup_kin(kin);
    mn_odom_config_t cfg;
    make_cfg(&cfg, mode);
    const int32_t c0[4] = {0, 0, 0, 0};
    const mn_pose2d_t p0 = {x, y, theta};
    assert_int_equal(mn_odomq_init(q, kin, &cfg, c0, &p0, DT), MN_OK);
}

static double wrap_pi(double a)
{
    return remainder(a, 2 * EST_PI);
}

/* The generator of the long-run heading test (diff_harness.h's). */
static diff_rng_t long_rng;

/* The drive: segments of 250 ticks (straight, strafe, arcs, spins, reversals, diagonal) at up to
 * 2 m/s, approached with an acceleration limit; slips injected on single wheels and on pairs. */
typedef struct drive {
    double v[3];           /* current twist */
    double angle[4];       /* true wheel angle, rad */
    double slip_angle[4];  /* extra wheel angle from slips */
    int32_t counts[4];
} drive_t;

static const double segments[10][3] = {
    {2.0, 0.0, 0.0},  {0.0, -1.5, 0.0}, {1.2, 0.0, 1.5},  {0.0, 0.0, 3.0},  {-1.8, 0.5, 0.0},
    {1.0, 0.8, -2.0}, {1.4, 1.4, 0.0},  {0.3, 0.0, -4.0}, {0.2, -0.1, 0.3}, {2.0, 0.0, 0.5},
};

/* One tick of the drive: fills both inputs (same counts, gyro, setpoints, commands); returns
 * the slipping-wheel mask injected. */
static uint8_t drive_step(drive_t *dr, const mn_kinematics_t *kin, int k, diff_rng_t *rng, mn_odom_input_t *fin,
                          mn_odomq_input_t *qin)
{
    const double *target = segments[(k / 250) % 10];
    for (int j = 0; j < 3; j++) {
        const double lim = j < 2 ? 4.0 * DT : 8.0 * DT; /* 4 m/s^2, 8 rad/s^2 */
        double dv = target[j] - dr->v[j];
        dv = dv > lim ? lim : (dv < -lim ? -lim : dv);
        dr->v[j] += dv;
    }
    mn_chassis_speeds_t ch = {dr->v[0], dr->v[1], dr->v[2]};
    mn_wheel_speeds_t w;
    assert_int_equal(mn_kin_inverse(kin, &ch, &w), MN_OK);
    /* slips: bursts of 8 ticks every 61 ticks; every third burst two wheels (one per diagonal
     * pair: both front wheels, or both rear) */
    uint8_t mask = 0;
    const int burst = k / 61, in_burst = k % 61;
    if (in_burst >= 20 && in_burst < 28) {
        if (burst % 3 == 2) {
            mask = (burst / 3) % 2 ? 0x3u : 0xCu;
        } else {
            mask = (uint8_t)(1u << (burst % 4));
        }
    }
    const double slip_radps = (burst % 2 ? 6.0 : -5.0);
    for (int i = 0; i < 4; i++) {
        const double s = (mask & (1u << i)) ? slip_radps : 0.0;
        dr->angle[i] += w.w_radps[i] * DT;
        dr->slip_angle[i] += s * DT;
        dr->counts[i] = (int32_t)floor((dr->angle[i] + dr->slip_angle[i]) / RAD_PER_COUNT);
        fin->counts[i] = qin->counts[i] = dr->counts[i];
        qin->setpoint_q16radps[i] = (int32_t)lrint(w.w_radps[i] * 65536.0);
        fin->setpoint_radps[i] = qin->setpoint_q16radps[i] / 65536.0; /* the same setpoint */
        double cmd = w.w_radps[i] / 52.9 + (s > 0 ? 0.15 : (s < 0 ? -0.15 : 0.0)) + 0.01 * diff_uniform(rng);
        cmd = cmd > 1 ? 1 : (cmd < -1 ? -1 : cmd);
        qin->motor_cmd_q15[i] = mn_q_duty_q15((mn_real_t)cmd);
        fin->motor_cmd[i] = qin->motor_cmd_q15[i] / 32768.0; /* the same duty */
    }
    const double g = dr->v[2] + 0.002 * diff_uniform(rng);
    qin->gyro_q16radps = (int32_t)lrint(g * 65536.0);
    fin->gyro_rate_radps = qin->gyro_q16radps / 65536.0; /* the same reading */
    fin->gyro_valid = qin->gyro_valid = (k % 500) < 480;  /* gyro dropouts: the wheels fallback */
    fin->setpoint_valid = qin->setpoint_valid = true;
    fin->motor_cmd_valid = qin->motor_cmd_valid = (k % 700) < 600;
    return mask;
}

/* A verdict difference is allowed only where a figure the decision compares is within a quantum
 * of its threshold (checked on the float figures). */
static int near_threshold(const mn_odometry_t *o, const mn_odom_report_t *rf, const mn_odomq_t *q)
{
    const double quantum = 4 * q->radps_per_bam + 1e-9; /* mismatch: a few bam per update */
    const mn_slip_id_t *sid = &o->slip;
    for (int p = 0; p < 2; p++) {
        const double d = fabs(sid->pair_c[p] * rf->gyro_mismatch_radps[sid->pair_tri[p]]);
        if (fabs(d - sid->cfg.pair_threshold_radps) <= fabs(sid->pair_c[p]) * quantum) {
            return 1;
        }
    }
    if (fabs(fabs(rf->residual_radps) - o->cfg.slip.residual_threshold_radps) <= 1e-9) {
        return 1;
    }
    /* paper triplet: two mismatches within a quantum of each other */
    for (int a = 0; a < 4; a++) {
        for (int b = 0; b < a; b++) {
            const double ma = fabs(rf->gyro_mismatch_radps[a]), mb = fabs(rf->gyro_mismatch_radps[b]);
            if (ma != mb && fabs(ma - mb) <= quantum) {
                return 1;
            }
        }
    }
    return 0;
}

/* One differential run: the float module and the twin on the same drive. */
typedef struct {
    uint8_t mode;
    mn_kinematics_t kin;
    mn_odometry_t o;
    mn_odomq_t q;
    drive_t dr;
    double off_x, off_y;      /* the twin starts from p0 quantised */
    double bound, heading_units;
    int same, slip_ticks, differ_far, named;
} odom_diff_t;

/* Step k: the drive's inputs to both, then each figure against the bound of mecanav/odometry_q.h. */
static void odom_diff_step(void *ctx, diff_rng_t *rng, int k, diff_stat_t *st)
{
    odom_diff_t *c = ctx;
    mn_odom_input_t fin;
    mn_odomq_input_t qin;
    memset(&fin, 0, sizeof fin);
    memset(&qin, 0, sizeof qin);
    const uint8_t injected = drive_step(&c->dr, &c->kin, k, rng, &fin, &qin);
    mn_odom_report_t rf, rc;
    mn_odomq_report_t rq;
    assert_int_equal(mn_odom_update(&c->o, &fin, DT, &rf), MN_OK);
    assert_int_equal(mn_odomq_update(&c->q, &qin, &rq), MN_OK);
    assert_int_equal(mn_odomq_report_to_float(&c->q, &rq, &rc), MN_OK);
    c->slip_ticks += injected != 0;
    assert_int_equal(rc.mode_used, rf.mode_used);
    assert_int_equal(rc.gyro_used, rf.gyro_used);
    for (int i = 0; i < 4; i++) {
        diff_check(st, k, "wheel rad/s", rc.wheel_radps[i], rf.wheel_radps[i], 1e-9);
        /* 1 bam floor each of triplet and gyro, the K quanta (2^-17 bam per unit) */
        diff_check(st, k, "gyro mismatch rad/s", rc.gyro_mismatch_radps[i], rf.gyro_mismatch_radps[i],
                   (2.0 + (fabs((double)qin.gyro_q16radps) + 4 * 8191.0) / 131072.0) * c->q.radps_per_bam + 1e-12);
    }
    diff_check(st, k, "residual rad/s", rc.residual_radps, rf.residual_radps, 1e-9);
    if (rq.slip_wheel == rf.slip_wheel && rq.slip_mask == rf.slip_mask && rq.triplet_used == rf.triplet_used &&
        rq.evidence == rf.evidence) {
        c->same++;
    } else {
        c->differ_far += !near_threshold(&c->o, &rf, &c->q);
    }
    /* the pose bound grows with each step's displacement (rad: the float step) */
    const double step_x = fabs(rf.chassis.vx_mps) * DT, step_y = fabs(rf.chassis.vy_mps) * DT;
    /* + a slip tick's correction, rounded to 2^-16 m without a remainder */
    c->bound += U_ERR * (step_x + step_y) + (rq.slip_mask != 0 && c->mode == MN_ODOM_SLIP_ID ? 0.5 / 65536.0 : 0.0);
    c->named += rq.slip_mask != 0;
    c->heading_units += rf.mode_used == MN_ODOM_WHEELS ? fabs(rf.chassis.omega_radps) * DT / BAM_RAD / 5666.0
                                                       : fabs((double)qin.gyro_q16radps);
    mn_pose2d_t pf, pq;
    assert_int_equal(mn_odom_get_pose(&c->o, &pf), MN_OK);
    assert_int_equal(mn_odomq_get_pose(&c->q, &pq), MN_OK);
    diff_check(st, k, "x m", pq.x_m - c->off_x, pf.x_m, c->bound + POS_LSB_SLACK);
    diff_check(st, k, "y m", pq.y_m - c->off_y, pf.y_m, c->bound + POS_LSB_SLACK);
    /* heading: 1 bam floor + K quantisation (2^-17 bam per unit) + the start's bam rounding */
    diff_check(st, k, "heading rad", wrap_pi(pq.theta_rad - pf.theta_rad), 0.0,
               (2.0 + c->heading_units / 131072.0) * BAM_RAD + 1e-12);
}

static void run_differential(uint8_t mode)
{
    enum { N = 2500 };
    static odom_diff_t c;
    memset(&c, 0, sizeof c);
    c.mode = mode;
    mn_odom_config_t cfg;
    setup_kin(&c.kin);
    make_cfg(&cfg, mode);
    const int32_t c0[4] = {0, 0, 0, 0};
    const mn_pose2d_t p0 = {0.5, -0.25, 0.3};
    assert_int_equal(mn_odom_init(&c.o, &c.kin, &cfg, c0, &p0), MN_OK);
    assert_int_equal(mn_odomq_init(&c.q, &c.kin, &cfg, c0, &p0, DT), MN_OK);
    mn_pose2d_t q0;
    assert_int_equal(mn_odomq_get_pose(&c.q, &q0), MN_OK);
    c.off_x = q0.x_m - p0.x_m;
    c.off_y = q0.y_m - p0.y_m;
    char name[32];
    snprintf(name, sizeof name, "odomq mode %u", mode);
    diff_run(name, 2463534242u, N, odom_diff_step, &c);
    printf("mode %u: %d ticks (%d with injected slip, %d with a wheel named), verdicts equal on %d (%.2f %%), "
           "pose bound at the end %.3g m\n",
           mode, N, c.slip_ticks, c.named, c.same, 100.0 * c.same / N, c.bound);
    if (mode >= MN_ODOM_PAPER_TRIPLET) {
        assert_true(c.named > N / 20); /* the slip paths ran */
    }
    assert_true(c.same * 100 >= 99 * N);
    assert_int_equal(c.differ_far, 0);
    assert_true(c.slip_ticks > N / 10);
}

static void test_differential_wheels(void **state)
{
    (void)state;
    run_differential(MN_ODOM_WHEELS);
}

static void test_differential_lsq_gyro(void **state)
{
    (void)state;
    run_differential(MN_ODOM_LSQ_GYRO);
}

static void test_differential_paper_triplet(void **state)
{
    (void)state;
    run_differential(MN_ODOM_PAPER_TRIPLET);
}

static void test_differential_slip_id(void **state)
{
    (void)state;
    run_differential(MN_ODOM_SLIP_ID);
}

/* Hand-derived forward kinematics of the X layout (the wheel equations of docs/derivations/kinematics.md). */
static void hand_forward(const double w[4], double *vx, double *vy, double *om)
{
    *vx = RAD * (w[0] + w[1] + w[2] + w[3]) / 4;
    *vy = RAD * (-w[0] + w[1] + w[2] - w[3]) / 4;
    *om = RAD * (-w[0] + w[1] - w[2] + w[3]) / (4 * (LX + LY));
}

/* Closed-form pose after time t at constant robot-frame twist from the origin. */
static void arc_closed_form(double vx, double vy, double om, double t, double *x, double *y, double *th)
{
    const double a = om * t;
    if (fabs(om) < 1e-12) {
        *x = vx * t;
        *y = vy * t;
    } else {
        *x = (vx * sin(a) - vy * (1 - cos(a))) / om;
        *y = (vx * (1 - cos(a)) + vy * sin(a)) / om;
    }
    *th = wrap_pi(a);
}

/* Constant integer count deltas and a constant gyro: the robot moves on the circle arc of that
 * twist (LSQ_GYRO: translation from the wheels, rotation from the gyro; WHEELS: both from the
 * wheels), sampled at every tick. */
static void test_constant_twist_arc(void **state)
{
    (void)state;
    mn_kinematics_t kin;
    setup_kin(&kin);
    const int32_t delta[4] = {900, 1300, 1000, 1200}; /* consistent: 900 + 1300 = 1000 + 1200 */
    const int32_t gyro_q16 = 65536;                   /* 1 rad/s */
    double w[4];
    for (int i = 0; i < 4; i++) {
        w[i] = delta[i] * RAD_PER_COUNT / DT;
    }
    double vx, vy, om_w;
    hand_forward(w, &vx, &vy, &om_w);
    for (int mode = MN_ODOM_WHEELS; mode <= MN_ODOM_LSQ_GYRO; mode++) {
        mn_odomq_t q;
        twin_at(&q, &kin, (uint8_t)mode, 0, 0, 0);
        mn_odomq_input_t in;
        memset(&in, 0, sizeof in);
        in.gyro_valid = true;
        in.gyro_q16radps = gyro_q16;
        const double om = mode == MN_ODOM_WHEELS ? om_w : 1.0;
        double bound = 0;
        for (int k = 1; k <= 400; k++) {
            for (int i = 0; i < 4; i++) {
                in.counts[i] += delta[i];
            }
            assert_int_equal(mn_odomq_update(&q, &in, NULL), MN_OK);
            bound += U_ERR * (fabs(vx) + fabs(vy)) * DT;
            double x, y, th;
            arc_closed_form(vx, vy, om, k * DT, &x, &y, &th);
            mn_pose2d_t p;
            assert_int_equal(mn_odomq_get_pose(&q, &p), MN_OK);
            assert_near(p.x_m, x, bound + POS_LSB_SLACK);
            assert_near(p.y_m, y, bound + POS_LSB_SLACK);
            /* 1 bam + the K quantum per update: 2^-17 bam per gyro unit (65536) or per count-sum (600) */
            assert_near(wrap_pi(p.theta_rad - th), 0, (2.0 + k * (mode == MN_ODOM_WHEELS ? 600.0 : 65536.0) / 131072.0) * BAM_RAD);
        }
    }
}

/* Wheel deltas of a pure rotation (-n, n, -n, n): no translation row sees them, x and y stay
 * exactly where they were; the heading turns. */
static void test_pure_spin(void **state)
{
    (void)state;
    mn_kinematics_t kin;
    setup_kin(&kin);
    for (int mode = 0; mode < MN_ODOM_MODE_COUNT; mode++) {
        mn_odom_config_t cfg;
        make_cfg(&cfg, (uint8_t)mode);
        mn_odomq_t q;
        const int32_t c0[4] = {5, -7, 11, 13};
        const mn_pose2d_t p0 = {1.25, -2.5, 1.0};
        assert_int_equal(mn_odomq_init(&q, &kin, &cfg, c0, &p0, DT), MN_OK);
        mn_qpose_t start;
        assert_int_equal(mn_odomq_get_qpose(&q, &start), MN_OK);
        mn_odomq_input_t in;
        memset(&in, 0, sizeof in);
        memcpy(in.counts, c0, sizeof c0);
        in.gyro_valid = true;
        /* 3 rad/s of robot rotation: wheel rad/s = (lx + ly) om / r */
        const int32_t n = (int32_t)lrint((LX + LY) * 3.0 / RAD * DT / RAD_PER_COUNT);
        double om_w;
        {
            const double w[4] = {-n * RAD_PER_COUNT / DT, n * RAD_PER_COUNT / DT, -n * RAD_PER_COUNT / DT,
                                 n * RAD_PER_COUNT / DT};
            double vx, vy;
            hand_forward(w, &vx, &vy, &om_w);
        }
        in.gyro_q16radps = (int32_t)lrint(om_w * 65536.0);
        for (int k = 1; k <= 300; k++) {
            in.counts[0] -= n;
            in.counts[1] += n;
            in.counts[2] -= n;
            in.counts[3] += n;
            mn_odomq_report_t r;
            assert_int_equal(mn_odomq_update(&q, &in, &r), MN_OK);
            assert_int_equal(r.dx_q16m, 0);
            assert_int_equal(r.dy_q16m, 0);
            assert_int_equal(r.slip_mask, 0);
            mn_qpose_t p;
            assert_int_equal(mn_odomq_get_qpose(&q, &p), MN_OK);
            assert_int_equal(p.x_q16m, start.x_q16m);
            assert_int_equal(p.y_q16m, start.y_q16m);
        }
        mn_pose2d_t p;
        assert_int_equal(mn_odomq_get_pose(&q, &p), MN_OK);
        /* 300 ticks at om_w (the wheels) or the gyro's reading of it: 9 rad of turn from 1.0 rad */
        const double om = mode == MN_ODOM_WHEELS ? om_w : in.gyro_q16radps / 65536.0;
        const double units = mode == MN_ODOM_WHEELS ? 4.0 * n : fabs((double)in.gyro_q16radps);
        assert_near(wrap_pi(p.theta_rad - (1.0 + 300 * DT * om)), 0, (2.0 + 300 * units / 131072.0) * BAM_RAD);
    }
}

/* The heading crosses +-pi both ways: the float pose stays in [-pi, pi) and continuous mod 2 pi,
 * the binary angle wraps by unsigned overflow, cos/sin follow it. */
static void test_heading_wrap(void **state)
{
    (void)state;
    mn_kinematics_t kin;
    mn_odomq_t q;
    twin_at(&q, &kin, MN_ODOM_LSQ_GYRO, 0, 0, 3.0);
    mn_odomq_input_t in;
    memset(&in, 0, sizeof in);
    in.gyro_valid = true;
    double expect = mn_q_rad_from_bam(q.pose.theta_bam);
    int crossed = 0;
    for (int k = 0; k < 600; k++) {
        const double om = k < 300 ? 2.0 : -2.5;
        in.gyro_q16radps = (int32_t)lrint(om * 65536.0);
        double prev;
        mn_pose2d_t p;
        assert_int_equal(mn_odomq_get_pose(&q, &p), MN_OK);
        prev = p.theta_rad;
        assert_int_equal(mn_odomq_update(&q, &in, NULL), MN_OK);
        expect += in.gyro_q16radps / 65536.0 * DT;
        assert_int_equal(mn_odomq_get_pose(&q, &p), MN_OK);
        assert_true(p.theta_rad >= -EST_PI && p.theta_rad < EST_PI);
        assert_near(wrap_pi(p.theta_rad - expect), 0, (2.0 + (k + 1) * 163840.0 / 131072.0) * BAM_RAD);
        crossed += fabs(p.theta_rad - prev) > EST_PI;
        mn_qpose_t qp;
        assert_int_equal(mn_odomq_get_qpose(&q, &qp), MN_OK);
        assert_true(abs((int)qp.cos_q14 - (int)lrint(cos(p.theta_rad) * 16384.0)) <= 1);
        assert_true(abs((int)qp.sin_q14 - (int)lrint(sin(p.theta_rad) * 16384.0)) <= 1);
    }
    assert_true(crossed >= 2);
}

/* One hour of 100 Hz gyro integration: the binary angle is exactly the floor of the running sum of
 * gyro * K (remainder kept: no drift at all), and K is its definition dt 2^16 / (2 pi) bam per
 * unit within its 2^-17 quantum. */
static void test_long_run_heading(void **state)
{
    (void)state;
    static mn_kinematics_t kin;
    static mn_odomq_t q;
    twin_at(&q, &kin, MN_ODOM_SLIP_ID, 0, 0, 0);
    long_rng = diff_rng(1);
    const double k_def = DT * 65536.0 / (2 * EST_PI);
    const double k_q = q.k_gyro.hi + q.k_gyro.lo / 65536.0;
    assert_near(k_q, k_def, 1.0 / 131072.0);
    mn_odomq_input_t in;
    memset(&in, 0, sizeof in);
    in.gyro_valid = true;
    __int128 sum_k = 0; /* sum of g * K in 2^-16 bam, exact */
    int64_t sum_g = 0;
    for (int k = 0; k < 360000; k++) {
        in.gyro_q16radps = (int32_t)lrint((0.7 + 1.3 * sin(k * 1e-3) + 0.05 * diff_uniform(&long_rng)) * 65536.0);
        assert_int_equal(mn_odomq_update(&q, &in, NULL), MN_OK);
        sum_g += in.gyro_q16radps;
        sum_k += (__int128)in.gyro_q16radps * ((int64_t)q.k_gyro.hi * 65536 + q.k_gyro.lo);
    }
    /* the remainder bound: theta_bam = floor(sum / 2^16) mod 2^32, exactly */
    const __int128 fl = sum_k >= 0 ? sum_k / 65536 : -((-sum_k + 65535) / 65536);
    assert_int_equal(q.pose.theta_bam, (uint32_t)(uint64_t)fl);
    /* against the ideal integral sum g dt: the K quantum over sum |g| (all positive here) */
    const double ideal = (double)sum_g / 65536.0 * DT;
    mn_pose2d_t p;
    assert_int_equal(mn_odomq_get_pose(&q, &p), MN_OK);
    const double bound = (1.0 + (double)sum_g / 131072.0) * BAM_RAD;
    printf("1 h: %.1f rad integrated, |theta - ideal| = %.3g rad (bound %.3g rad)\n", ideal,
           fabs(wrap_pi(p.theta_rad - ideal)), bound);
    assert_near(wrap_pi(p.theta_rad - ideal), 0, bound);
}

/* The float report of the twin matches the definitions of its integer units. */
static void test_report_units(void **state)
{
    (void)state;
    mn_kinematics_t kin;
    mn_odomq_t q;
    twin_at(&q, &kin, MN_ODOM_LSQ_GYRO, 0, 0, 0);
    mn_odomq_input_t in;
    memset(&in, 0, sizeof in);
    const int32_t d[4] = {1000, 1100, 1050, 1000};
    memcpy(in.counts, d, sizeof d);
    in.gyro_valid = true;
    in.gyro_q16radps = 6554;
    mn_odomq_report_t r;
    mn_odom_report_t f;
    assert_int_equal(mn_odomq_update(&q, &in, &r), MN_OK);
    assert_int_equal(mn_odomq_report_to_float(&q, &r, &f), MN_OK);
    double w[4], vx, vy, om;
    for (int i = 0; i < 4; i++) {
        assert_int_equal(r.delta_counts[i], d[i]);
        w[i] = d[i] * RAD_PER_COUNT / DT;
        assert_near(f.wheel_radps[i], w[i], 1e-9);
    }
    hand_forward(w, &vx, &vy, &om);
    assert_int_equal(r.residual_counts, d[0] + d[1] - d[2] - d[3]); /* n = (1, 1, -1, -1) / 2 */
    assert_near(f.residual_radps, 0.5 * (w[0] + w[1] - w[2] - w[3]), 1e-9);
    assert_near(f.chassis.vx_mps, vx, 1.0 / 65536.0 / DT);
    assert_near(f.chassis.vy_mps, vy, 1.0 / 65536.0 / DT);
    assert_near(f.chassis.omega_radps, 6554 / 65536.0, 2 * BAM_RAD / DT);
    /* triplet without FL: omega = r (w_FR - w_RL) / (2 (lx + ly)) */
    assert_near(f.triplet_omega_radps[0], RAD * (w[1] - w[2]) / (2 * (LX + LY)), 2 * BAM_RAD / DT);
    assert_near(f.gyro_mismatch_radps[0], RAD * (w[1] - w[2]) / (2 * (LX + LY)) - 6554 / 65536.0, 3 * BAM_RAD / DT);
}

static void test_errors_state_untouched(void **state)
{
    (void)state;
    mn_kinematics_t kin;
    setup_kin(&kin);
    mn_odom_config_t cfg;
    make_cfg(&cfg, MN_ODOM_SLIP_ID);
    static mn_odomq_t q, before;
    const int32_t c0[4] = {0, 0, 0, 0};
    const mn_pose2d_t p0 = {0, 0, 0};
    /* init errors leave q untouched */
    memset(&q, 0x5A, sizeof q);
    memcpy(&before, &q, sizeof q);
    assert_int_equal(mn_odomq_init(NULL, &kin, &cfg, c0, &p0, DT), MN_ERR_NULL);
    assert_int_equal(mn_odomq_init(&q, NULL, &cfg, c0, &p0, DT), MN_ERR_NULL);
    assert_int_equal(mn_odomq_init(&q, &kin, NULL, c0, &p0, DT), MN_ERR_NULL);
    assert_int_equal(mn_odomq_init(&q, &kin, &cfg, NULL, &p0, DT), MN_ERR_NULL);
    assert_int_equal(mn_odomq_init(&q, &kin, &cfg, c0, NULL, DT), MN_ERR_NULL);
    assert_int_equal(mn_odomq_init(&q, &kin, &cfg, c0, &p0, NAN), MN_ERR_NONFINITE);
    assert_int_equal(mn_odomq_init(&q, &kin, &cfg, c0, &p0, 0.0), MN_ERR_RANGE);
    assert_int_equal(mn_odomq_init(&q, &kin, &cfg, c0, &p0, 5.0), MN_ERR_RANGE);
    const mn_pose2d_t far = {40000.0, 0, 0};
    assert_int_equal(mn_odomq_init(&q, &kin, &cfg, c0, &far, DT), MN_ERR_RANGE);
    /* a layout whose rows are not uniform (one larger wheel): the twin refuses it */
    mn_wheel_geom_t wg[4];
    const double xs[4] = {LX, LX, -LX, -LX}, ys[4] = {LY, -LY, LY, -LY}, ga[4] = {-0.785398163397448,
                                                                              0.785398163397448,
                                                                              0.785398163397448,
                                                                              -0.785398163397448};
    for (int i = 0; i < 4; i++) {
        wg[i].x_m = xs[i];
        wg[i].y_m = ys[i];
        wg[i].drive_angle_rad = 0;
        wg[i].roller_angle_rad = ga[i];
        wg[i].radius_m = i == 0 ? 0.09 : RAD;
    }
    mn_kinematics_t odd;
    assert_int_equal(mn_kin_init(&odd, wg), MN_OK);
    assert_int_equal(mn_odomq_init(&q, &odd, &cfg, c0, &p0, DT), MN_ERR_RANGE);
    /* an encoder so coarse that a count is more than 32767 bam of triplet rotation */
    mn_odom_config_t coarse = cfg;
    coarse.encoder.counts_per_turn = 16;
    coarse.encoder.decoding = 1;
    coarse.encoder.gear_ratio = 1.0;
    assert_int_equal(mn_odomq_init(&q, &kin, &coarse, c0, &p0, DT), MN_ERR_RANGE);
    assert_memory_equal(&q, &before, sizeof q);
    /* uninitialised */
    mn_odomq_input_t in;
    memset(&in, 0, sizeof in);
    memset(&q, 0, sizeof q);
    assert_int_equal(mn_odomq_update(&q, &in, NULL), MN_ERR_STATE);

    assert_int_equal(mn_odomq_init(&q, &kin, &cfg, c0, &p0, DT), MN_OK);
    in.gyro_valid = true;
    in.setpoint_valid = true;
    in.motor_cmd_valid = true;
    for (int k = 0; k < 3; k++) { /* some history first */
        for (int i = 0; i < 4; i++) {
            in.counts[i] += 1000 + (k == 1 && i == 0 ? 300 : 0);
            in.setpoint_q16radps[i] = 20 * 65536;
            in.motor_cmd_q15[i] = 16384;
        }
        assert_int_equal(mn_odomq_update(&q, &in, NULL), MN_OK);
    }
    memcpy(&before, &q, sizeof q);
    mn_odomq_report_t rep, rep0;
    memset(&rep, 0x33, sizeof rep);
    memcpy(&rep0, &rep, sizeof rep);
    mn_odomq_input_t bad = in;
    for (int i = 0; i < 4; i++) {
        bad.counts[i] += 1000;
    }
    assert_int_equal(mn_odomq_update(NULL, &bad, &rep), MN_ERR_NULL);
    assert_int_equal(mn_odomq_update(&q, NULL, &rep), MN_ERR_NULL);
    mn_odomq_input_t b = bad;
    b.counts[1] += q.max_delta_counts; /* delta = 1000 + limit */
    assert_int_equal(mn_odomq_update(&q, &b, &rep), MN_ERR_RANGE);
    b = bad;
    b.counts[2] = (int32_t)((uint32_t)b.counts[2] + 0x80000000u); /* a wrapped counter jump */
    assert_int_equal(mn_odomq_update(&q, &b, &rep), MN_ERR_RANGE);
    b = bad;
    b.gyro_q16radps = (int32_t)(0.51 / DT * 65536.0); /* more than 0.5 rad per update */
    assert_int_equal(mn_odomq_update(&q, &b, &rep), MN_ERR_RANGE);
    assert_memory_equal(&q, &before, sizeof q);
    assert_memory_equal(&rep, &rep0, sizeof rep);
    /* the same update, valid, goes through: every int32 setpoint and int16 duty is valid */
    b = bad;
    b.motor_cmd_q15[0] = INT16_MIN;
    b.motor_cmd_q15[1] = INT16_MAX;
    b.setpoint_q16radps[0] = INT32_MIN;
    b.setpoint_q16radps[1] = INT32_MAX;
    assert_int_equal(mn_odomq_update(&q, &b, &rep), MN_OK);
    /* getters and the rest */
    mn_pose2d_t p;
    mn_qpose_t qp;
    mn_odom_report_t fr;
    assert_int_equal(mn_odomq_get_pose(NULL, &p), MN_ERR_NULL);
    assert_int_equal(mn_odomq_get_pose(&q, NULL), MN_ERR_NULL);
    assert_int_equal(mn_odomq_get_qpose(NULL, &qp), MN_ERR_NULL);
    assert_int_equal(mn_odomq_get_qpose(&q, NULL), MN_ERR_NULL);
    assert_int_equal(mn_odomq_report_to_float(&q, NULL, &fr), MN_ERR_NULL);
    assert_int_equal(mn_odomq_report_to_float(NULL, &rep, &fr), MN_ERR_NULL);
    assert_int_equal(mn_odomq_set_mode(NULL, MN_ODOM_WHEELS), MN_ERR_NULL);
    memcpy(&before, &q, sizeof q);
    assert_int_equal(mn_odomq_set_mode(&q, (mn_odom_mode_t)7), MN_ERR_RANGE);
    assert_int_equal(mn_odomq_reset(&q, NULL, &p0), MN_ERR_NULL);
    assert_int_equal(mn_odomq_reset(&q, c0, &far), MN_ERR_RANGE);
    const mn_pose2d_t nan_pose = {NAN, 0, 0};
    assert_int_equal(mn_odomq_reset(&q, c0, &nan_pose), MN_ERR_NONFINITE);
    assert_memory_equal(&q, &before, sizeof q);
    assert_int_equal(mn_odomq_set_mode(&q, MN_ODOM_PAPER_TRIPLET), MN_OK);
    assert_int_equal(q.f.cfg.mode, MN_ODOM_PAPER_TRIPLET);
    const mn_pose2d_t p1 = {1.0, 2.0, -0.5};
    assert_int_equal(mn_odomq_reset(&q, c0, &p1), MN_OK);
    assert_int_equal(mn_odomq_get_pose(&q, &p), MN_OK);
    assert_near(p.x_m, 1.0, 1.0 / 65536.0);
    assert_near(p.y_m, 2.0, 1.0 / 65536.0);
    assert_near(p.theta_rad, -0.5, 1e-8);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_differential_wheels),
        cmocka_unit_test(test_differential_lsq_gyro),
        cmocka_unit_test(test_differential_paper_triplet),
        cmocka_unit_test(test_differential_slip_id),
        cmocka_unit_test(test_constant_twist_arc),
        cmocka_unit_test(test_pure_spin),
        cmocka_unit_test(test_heading_wrap),
        cmocka_unit_test(test_long_run_heading),
        cmocka_unit_test(test_report_units),
        cmocka_unit_test(test_errors_state_untouched),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
