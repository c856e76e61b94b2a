/* Fixed-point twin of the position controller (mecanav/posctl_q.h): differential test against the
 * float controller (double here) on an ideal plant, and independent checks of the profile, the
 * acceleration limit, desaturation, stop and bad input. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <string.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <cmocka.h>

#include "mecanav/fixed.h"
#include "mecanav/kinematics.h"
#include "mecanav/posctl.h"
#include "mecanav/posctl_q.h"
#include "mecanav/posctl_ref.h"

#include "diff_harness.h"
#include "posctl_fixture.h"

#define DT 0.01

/* Exact integration of a constant robot-frame twist over dt (arc). */
static void integrate(mn_pose2d_t *p, double vx, double vy, double w, double dt)
{
    double th = p->theta_rad, dth = w * dt, fx, fy;
    if (fabs(dth) < 1e-9) {
        fx = vx * dt;
        fy = vy * dt;
    } else {
        double s = sin(dth) / w, c = (1 - cos(dth)) / w;
        fx = vx * s - vy * c;
        fy = vx * c + vy * s;
    }
    p->x_m += cos(th) * fx - sin(th) * fy;
    p->y_m += sin(th) * fx + cos(th) * fy;
    p->theta_rad = atan2(sin(th + dth), cos(th + dth));
}

static void to_q(const mn_pose2d_t *p, mn_qpose_t *qp)
{
    assert_int_equal(mn_qpose_from_pose(p, qp), MN_OK);
}

/* One step of the twin at the plant's pose p: its output and the output as the float module's. */
static void twin_tick(mn_posctlq_t *q, const mn_pose2d_t *p, mn_posctlq_output_t *o, mn_posctl_output_t *f)
{
    mn_qpose_t qp;
    to_q(p, &qp);
    assert_int_equal(mn_posctlq_step(q, &qp, o), MN_OK);
    assert_int_equal(mn_posctlq_output_to_float(q, o, f), MN_OK);
}

/*
 * Tolerance on the wheel commands of the twin against the float controller, both stepping on the
 * same poses (lockstep), derived from the resolutions (docs/derivations/posctl_q.md):
 *   errors s, c, d: pose and waypoints rounded to 2^-16 m (2 x 7.6e-6), unit vector Q14 with
 *     |u| error <= 1.2e-4 (direction and length) over |p - B| <= 3 m: 3.6e-4 m, total ~4e-4 m;
 *     through the profile and the cross gain (slopes <= k = 4 /s): 1.6e-3 m/s;
 *   speeds: square root in 2^-12 (1.2e-4), its argument's distance in 2^-12 m x slope k (4.9e-4),
 *     the field -> robot rotation in 2^-12 per component and cos/sin Q14 (1.2e-4 + 1e-4);
 *     together 8.4e-4 m/s per component;
 *   stored command under the acceleration limit: amax dt rounded to 2^-16 (<= 7.6e-6 per step)
 *     plus the budget's rounded square root (7.6e-6): 1.5e-5 per limited step, over at most
 *     200 limited steps: 3.0e-3 m/s;
 *   sum 5.5e-3 m/s per component; wheel = (+-vx +-vy)/r +- (lx+ly) w / r: 2 x 13.12 x 5.5e-3 =
 *     0.144 rad/s, the rate (same terms with k_heading 4, alpha: 5e-3 rad/s x 6.17 = 0.031),
 *     wheel rounding 2^-23 and the output's 2^-16 (7.6e-6): TOL_W = 0.18 rad/s (1.4 % of the 13 rad/s
 *     of 1 m/s).
 * Steps where the two controllers are on different segments or modes (a waypoint event one tick
 * apart: the projection within the error of a threshold) are not compared; EVENT_SLACK bounds
 * how many there may be per event.
 */
#define TOL_W 0.18
#define EVENT_SLACK 2

typedef struct {
    int arrive_tick;          /* first tick with arrived, -1 if none */
    uint8_t seq[64];          /* target indices in order of first appearance */
    int nseq;
    int skipped;              /* lockstep: ticks on different segment/mode */
    double max_dw;            /* lockstep: max |wheel difference| on compared ticks */
    mn_pose2d_t final;
} run_t;

static void seq_add(run_t *r, uint8_t idx)
{
    if (r->nseq == 0 || r->seq[r->nseq - 1] != idx) {
        assert_true(r->nseq < 64);
        r->seq[r->nseq++] = idx;
    }
}

/* One controller in closed loop on its own plant: the float one (cos/sin given, as the master) or
 * the twin. */
static run_t run_closed(bool twin, const mn_posctl_config_t *c, mn_pose2d_t p, const mn_pose2d_t *start,
                        const mn_pose2d_t *wps, uint8_t n, int ticks)
{
    run_t r;
    memset(&r, 0, sizeof r);
    r.arrive_tick = -1;
    static mn_posctl_t pc;
    static mn_posctlq_t q;
    if (twin) {
        assert_int_equal(mn_posctlq_init(&q, c, &kin, DT), MN_OK);
        assert_int_equal(mn_posctlq_set_path(&q, start, wps, n), MN_OK);
    } else {
        assert_int_equal(mn_posctl_init(&pc, c, &kin), MN_OK);
        assert_int_equal(mn_posctl_set_path(&pc, start, wps, n), MN_OK);
    }
    for (int k = 0; k < ticks; ++k) {
        mn_posctl_output_t f;
        if (twin) {
            mn_posctlq_output_t o;
            twin_tick(&q, &p, &o, &f);
        } else {
            assert_int_equal(mn_posctl_step_cs(&pc, &p, cos(p.theta_rad), sin(p.theta_rad), DT, &f), MN_OK);
        }
        seq_add(&r, f.target_index);
        if (f.arrived && r.arrive_tick < 0) {
            r.arrive_tick = k;
        }
        integrate(&p, f.chassis.vx_mps, f.chassis.vy_mps, f.chassis.omega_radps, DT);
    }
    r.final = p;
    return r;
}

/* Both on the float controller's plant (lockstep), through the shared differential harness: at
 * each tick both step on the same pose, the plant's plus a measurement noise from the seed
 * (NOISE_M, NOISE_RAD: what the odometry hands over differs from the truth), and on ticks where
 * both are on the same segment and mode each wheel is compared within TOL_W (the bound of
 * mecanav/posctl_q.h) and the reference poses within 1 mm and 1e-6 rad. */
#define NOISE_M 0.0005
#define NOISE_RAD 0.0005

typedef struct {
    mn_posctl_t pc;
    mn_posctlq_t q;
    mn_pose2d_t p;
    run_t r;
} lockstep_t;

static void lockstep_step(void *ctx, diff_rng_t *rng, int k, diff_stat_t *st)
{
    lockstep_t *l = ctx;
    mn_pose2d_t m = l->p;
    m.x_m += NOISE_M * diff_uniform(rng);
    m.y_m += NOISE_M * diff_uniform(rng);
    const double th = m.theta_rad + NOISE_RAD * diff_uniform(rng);
    m.theta_rad = atan2(sin(th), cos(th));
    mn_posctl_output_t o;
    assert_int_equal(mn_posctl_step_cs(&l->pc, &m, cos(m.theta_rad), sin(m.theta_rad), DT, &o), MN_OK);
    mn_qpose_t qp;
    to_q(&m, &qp);
    mn_posctlq_output_t oq;
    assert_int_equal(mn_posctlq_step(&l->q, &qp, &oq), MN_OK);
    if (oq.target_index != o.target_index || oq.mode != o.mode) {
        l->r.skipped++;
    } else {
        for (int i = 0; i < MN_WHEEL_COUNT; ++i) {
            diff_check(st, k, "wheel rad/s", oq.wheel_q16radps[i] / 65536.0, o.wheels.w_radps[i], TOL_W);
            l->r.max_dw = fmax(l->r.max_dw, fabs(oq.wheel_q16radps[i] / 65536.0 - o.wheels.w_radps[i]));
        }
        /* the reference pose: the same point of the same segment to the errors of s */
        mn_pose2d_t rf, rq;
        assert_int_equal(mn_posctl_reference(&l->pc, &o, &rf), MN_OK);
        assert_int_equal(mn_posctlq_reference(&l->q, &oq, &rq), MN_OK);
        diff_check(st, k, "reference distance m", hypot(rf.x_m - rq.x_m, rf.y_m - rq.y_m), 0.0, 1e-3);
        diff_check(st, k, "reference heading rad", rq.theta_rad, rf.theta_rad, 1e-6);
    }
    integrate(&l->p, o.chassis.vx_mps, o.chassis.vy_mps, o.chassis.omega_radps, DT);
}

static run_t run_lockstep(const mn_posctl_config_t *c, mn_pose2d_t p, const mn_pose2d_t *start,
                          const mn_pose2d_t *wps, uint8_t n, int ticks)
{
    static lockstep_t l;
    memset(&l, 0, sizeof l);
    l.r.arrive_tick = -1;
    l.p = p;
    assert_int_equal(mn_posctl_init(&l.pc, c, &kin), MN_OK);
    assert_int_equal(mn_posctl_set_path(&l.pc, start, wps, n), MN_OK);
    assert_int_equal(mn_posctlq_init(&l.q, c, &kin, DT), MN_OK);
    assert_int_equal(mn_posctlq_set_path(&l.q, start, wps, n), MN_OK);
    diff_run("posctlq lockstep", 7, ticks, lockstep_step, &l);
    l.r.final = l.p;
    return l.r;
}

/* The differential criteria for one scenario; robot at p0, path set from start. */
static void differential(const mn_posctl_config_t *c, mn_pose2d_t p0, mn_pose2d_t start, const mn_pose2d_t *wps,
                         uint8_t n, int ticks, int events)
{
    const run_t f = run_closed(false, c, p0, &start, wps, n, ticks);
    const run_t t = run_closed(true, c, p0, &start, wps, n, ticks);
    const run_t l = run_lockstep(c, p0, &start, wps, n, ticks);
    print_message("  float arrives at tick %d, twin %d; lockstep max |dw| %.4f rad/s, %d ticks skipped\n",
                  f.arrive_tick, t.arrive_tick, l.max_dw, l.skipped);
    assert_true(f.arrive_tick > 0);
    assert_true(t.arrive_tick > 0);
    assert_true(abs(t.arrive_tick - f.arrive_tick) <= 2);
    assert_int_equal(t.nseq, f.nseq);
    assert_memory_equal(t.seq, f.seq, (size_t)f.nseq);
    const mn_pose2d_t *g = &wps[n - 1];
    assert_true(hypot(t.final.x_m - g->x_m, t.final.y_m - g->y_m) <= c->pos_tol_m);
    assert_true(fabs(atan2(sin(t.final.theta_rad - g->theta_rad), cos(t.final.theta_rad - g->theta_rad))) <=
                c->heading_tol_rad);
    assert_true(l.max_dw <= TOL_W);
    assert_true(l.skipped <= EVENT_SLACK * events);
}

static void test_diff_straight(void **state)
{
    (void)state;
    const mn_posctl_config_t c = base_cfg();
    const mn_pose2d_t p0 = {0, 0, 0}, goal = {2, 0, 0};
    differential(&c, p0, p0, &goal, 1, 600, 1);
}

static void test_diff_square_stops(void **state)
{
    (void)state;
    const mn_posctl_config_t c = base_cfg();
    const mn_pose2d_t p0 = {0, 0, 0};
    const mn_pose2d_t wps[4] = {{1, 0, 0}, {1, 1, 1.5707963267948966}, {0, 1, 3.141592653589793}, {0, 0, -1.5707963267948966}};
    differential(&c, p0, p0, wps, 4, 2000, 4);
}

static void test_diff_polyline_pass_through(void **state)
{
    (void)state;
    const mn_posctl_config_t c = base_cfg();
    const mn_pose2d_t p0 = {0, 0, 0};
    const mn_pose2d_t wps[3] = {{1, 0.1, 0}, {2, 0.25, 0.1}, {3, 0.3, 0}};
    mn_posctl_t pc; /* the middle waypoints are pass-through: turns below corner_max_rad */
    assert_int_equal(mn_posctl_init(&pc, &c, &kin), MN_OK);
    assert_int_equal(mn_posctl_set_path(&pc, &p0, wps, 3), MN_OK);
    assert_int_equal(pc.stop_mask, 4);
    differential(&c, p0, p0, wps, 3, 900, 3);
}

static void test_diff_pure_rotation(void **state)
{
    (void)state;
    const mn_posctl_config_t c = base_cfg();
    const mn_pose2d_t p0 = {0.5, -0.2, 0.3}, goal = {0.5, -0.2, -2.0};
    differential(&c, p0, p0, &goal, 1, 600, 1);
}

static void test_diff_desaturation(void **state)
{
    (void)state;
    mn_posctl_config_t c = base_cfg();
    c.wheel_max_radps = 8.0; /* 1 m/s needs 13 rad/s */
    const mn_pose2d_t p0 = {0, 0, 0}, goal = {1.5, 1.0, 1.0};
    differential(&c, p0, p0, &goal, 1, 900, 1);
    /* and the wheels never above wheel_max, the twin desaturated at some point */
    static mn_posctlq_t q;
    assert_int_equal(mn_posctlq_init(&q, &c, &kin, DT), MN_OK);
    assert_int_equal(mn_posctlq_set_path(&q, &p0, &goal, 1), MN_OK);
    mn_pose2d_t p = p0;
    int desat = 0;
    for (int k = 0; k < 900; ++k) {
        mn_posctlq_output_t o;
        mn_posctl_output_t f;
        twin_tick(&q, &p, &o, &f);
        for (int i = 0; i < MN_WHEEL_COUNT; ++i) {
            /* + 2^-17: the output is rounded to 2^-16 rad/s */
            assert_true(fabs(o.wheel_q16radps[i] / 65536.0) <= c.wheel_max_radps + 0x1p-17 + 1e-6);
        }
        desat += o.desaturated;
        integrate(&p, f.chassis.vx_mps, f.chassis.vy_mps, f.chassis.omega_radps, DT);
    }
    assert_true(desat > 20);
}

static void test_diff_late_robot(void **state)
{
    (void)state;
    const mn_posctl_config_t c = base_cfg();
    const mn_pose2d_t start = {0, 0, 0}, p0 = {-0.3, 0.2, 0.1};
    const mn_pose2d_t goal = {2, 0, 0};
    differential(&c, p0, start, &goal, 1, 700, 1);
}

/* Profile: with the command converged (steps at one pose until the limit no longer acts) the
 * along-track command is min(vmax, P(d)), P from the formula of posctl.h computed here:
 * k d up to a / k^2, sqrt(2 a d - (a / k)^2) beyond. Tolerance: the square root in 2^-12 m/s
 * (1.2e-4), its distance in 2^-12 m times the slope <= k (3.7e-4), the Q12 rotation (1.2e-4),
 * a and k rounded to 2^-12, 2^-10 (relative 2e-4: 2e-4 m/s): 1e-3 m/s. */
static void test_profile_formula(void **state)
{
    (void)state;
    const mn_posctl_config_t c = base_cfg();
    const double a = c.amax_mps2, k = c.k_pos_per_s, vmax = c.vmax_mps;
    const double dists[] = {0.003, 0.02, 0.05, 0.0556, 0.08, 0.2, 0.5, 0.9, 1.0, 1.03, 1.5, -0.04, -0.3};
    static mn_posctlq_t q;
    for (size_t j = 0; j < sizeof dists / sizeof dists[0]; ++j) {
        const double d = dists[j];
        assert_int_equal(mn_posctlq_init(&q, &c, &kin, DT), MN_OK);
        const mn_pose2d_t start = {0, 0, 0}, goal = {2, 0, 0};
        assert_int_equal(mn_posctlq_set_path(&q, &start, &goal, 1), MN_OK);
        const mn_pose2d_t p = {2 - d, 0, 0};
        mn_qpose_t qp;
        to_q(&p, &qp);
        mn_posctlq_output_t o;
        for (int s = 0; s < 400; ++s) {
            assert_int_equal(mn_posctlq_step(&q, &qp, &o), MN_OK);
        }
        const double ad = fabs(d);
        double P = ad <= a / (k * k) ? k * ad : sqrt(2 * a * ad - (a / k) * (a / k));
        double v = fmin(vmax, P) * (d < 0 ? -1 : 1);
        mn_posctl_output_t f;
        assert_int_equal(mn_posctlq_output_to_float(&q, &o, &f), MN_OK);
        assert_true(fabs(f.chassis.vx_mps - v) <= 1e-3);
        assert_true(fabs(f.chassis.vy_mps) <= 1e-3);
        assert_true(fabs(f.dist_to_stop_m - d) <= 1e-4);
    }
}

/* The heading profile the same way: rate command min(omega_max, P(|e|; alpha_max, k_heading))
 * for a robot turning on the spot at heading error e, converged. Tolerance: 2^-12 rad/s of the
 * output, the gain k 2 pi 2^6 rounded (relative 3e-4, 6e-4 rad/s at 2 rad/s), |e| in 2^-22 turn
 * on the linear piece and 2^-12 rad on the square-root one (slope <= k: 1e-3 rad/s): 2e-3. */
static void test_heading_profile_formula(void **state)
{
    (void)state;
    const mn_posctl_config_t c = base_cfg();
    const double a = c.alpha_max_radps2, k = c.k_heading_per_s, wmax = c.omega_max_radps;
    const double errs[] = {0.02, 0.1, 0.25, 0.3, 0.6, 0.8, 1.5, 3.0, -0.05, -0.4, -2.0};
    static mn_posctlq_t q;
    for (size_t j = 0; j < sizeof errs / sizeof errs[0]; ++j) {
        const double e = errs[j];
        assert_int_equal(mn_posctlq_init(&q, &c, &kin, DT), MN_OK);
        const mn_pose2d_t start = {1, 1, 0}, goal = {1, 1, e};
        assert_int_equal(mn_posctlq_set_path(&q, &start, &goal, 1), MN_OK);
        mn_qpose_t qp;
        to_q(&start, &qp);
        mn_posctlq_output_t o;
        for (int s = 0; s < 400; ++s) {
            assert_int_equal(mn_posctlq_step(&q, &qp, &o), MN_OK);
        }
        const double ae = fabs(e);
        double P = ae <= a / (k * k) ? k * ae : sqrt(2 * a * ae - (a / k) * (a / k));
        const double w = fmin(wmax, P) * (e < 0 ? -1 : 1);
        mn_posctl_output_t f;
        assert_int_equal(mn_posctlq_output_to_float(&q, &o, &f), MN_OK);
        assert_true(fabs(f.chassis.omega_radps - w) <= 2e-3);
        assert_true(fabs(f.heading_err_rad - e) <= 1e-6);
    }
}

/* |dv| per step of the stored field-frame command <= amax dt + 2 x 2^-16 (amax dt rounded to
 * 2^-16, the budget's rounded square root), |dw| <= alpha_max dt + 2^-16, |v| <= vmax + 2^-11,
 * on an acceleration-limited start, a corner and a cross-track correction. */
static void test_limits(void **state)
{
    (void)state;
    mn_posctl_config_t c = base_cfg();
    static mn_posctlq_t q;
    assert_int_equal(mn_posctlq_init(&q, &c, &kin, DT), MN_OK);
    const mn_pose2d_t start = {0, 0.3, 0.5};
    const mn_pose2d_t wps[2] = {{1.5, 0, 0}, {1.5, 1.5, 1}};
    assert_int_equal(mn_posctlq_set_path(&q, &start, wps, 2), MN_OK);
    mn_pose2d_t p = {0, 0.5, 0.2}; /* 0.2 m off the first segment */
    double pvx = 0, pvy = 0, pw = 0;
    int limited = 0;
    for (int k = 0; k < 1500; ++k) {
        mn_posctlq_output_t o;
        mn_posctl_output_t f;
        twin_tick(&q, &p, &o, &f);
        const double vx = q.vfx_q16mps / 65536.0, vy = q.vfy_q16mps / 65536.0, w = q.omega_q16radps / 65536.0;
        const double dv = hypot(vx - pvx, vy - pvy);
        assert_true(dv <= c.amax_mps2 * DT + 2.0 / 65536);
        assert_true(fabs(w - pw) <= c.alpha_max_radps2 * DT + 1.0 / 65536);
        assert_true(hypot(vx, vy) <= c.vmax_mps + 1.0 / 2048);
        limited += dv > c.amax_mps2 * DT * 0.999;
        pvx = vx;
        pvy = vy;
        pw = w;
        integrate(&p, f.chassis.vx_mps, f.chassis.vy_mps, f.chassis.omega_radps, DT);
    }
    assert_true(limited > 100); /* the limit did act */
    assert_true(q.pc.mode == MN_POSCTL_ARRIVED);
}

static void test_stop_zero_output(void **state)
{
    (void)state;
    const mn_posctl_config_t c = base_cfg();
    static mn_posctlq_t q;
    assert_int_equal(mn_posctlq_init(&q, &c, &kin, DT), MN_OK);
    const mn_pose2d_t start = {0, 0, 0}, goal = {2, 0, 1};
    mn_qpose_t qp;
    to_q(&start, &qp);
    mn_posctlq_output_t o;
    assert_int_equal(mn_posctlq_step(&q, &qp, &o), MN_OK); /* idle before a path */
    assert_int_equal(o.mode, MN_POSCTL_IDLE);
    assert_int_equal(mn_posctlq_set_path(&q, &start, &goal, 1), MN_OK);
    for (int k = 0; k < 50; ++k) {
        assert_int_equal(mn_posctlq_step(&q, &qp, &o), MN_OK);
    }
    assert_true(fabs(o.wheel_q16radps[0] / 65536.0) > 0.5);
    assert_int_equal(mn_posctlq_stop(&q), MN_OK);
    assert_int_equal(mn_posctlq_step(&q, &qp, &o), MN_OK);
    assert_int_equal(o.mode, MN_POSCTL_IDLE);
    assert_false(o.arrived);
    for (int i = 0; i < MN_WHEEL_COUNT; ++i) {
        assert_true(o.wheel_q16radps[i] == 0);
    }
    assert_int_equal(o.vx_q16mps | o.vy_q16mps | o.omega_q16radps, 0);
    assert_int_equal(q.vfx_q16mps | q.vfy_q16mps | q.omega_q16radps, 0);
    assert_int_equal(mn_posctlq_stop(NULL), MN_ERR_NULL);
}

static void test_bad_input_untouched(void **state)
{
    (void)state;
    mn_posctl_config_t c = base_cfg();
    static mn_posctlq_t q, before;
    memset(&q, 0x5A, sizeof q);
    before = q;
    assert_int_equal(mn_posctlq_init(NULL, &c, &kin, DT), MN_ERR_NULL);
    assert_int_equal(mn_posctlq_init(&q, NULL, &kin, DT), MN_ERR_NULL);
    assert_int_equal(mn_posctlq_init(&q, &c, NULL, DT), MN_ERR_NULL);
    assert_int_equal(mn_posctlq_init(&q, &c, &kin, 0), MN_ERR_RANGE);
    assert_int_equal(mn_posctlq_init(&q, &c, &kin, NAN), MN_ERR_NONFINITE);
    c.vmax_mps = 0;
    assert_int_equal(mn_posctlq_init(&q, &c, &kin, DT), MN_ERR_RANGE);
    c = base_cfg();
    c.vmax_mps = 5; /* above the twin's range */
    assert_int_equal(mn_posctlq_init(&q, &c, &kin, DT), MN_ERR_RANGE);
    c = base_cfg();
    c.k_pos_per_s = 40;
    assert_int_equal(mn_posctlq_init(&q, &c, &kin, DT), MN_ERR_RANGE);
    c = base_cfg();
    c.amax_mps2 = 30; /* amax dt = 0.3 m/s */
    assert_int_equal(mn_posctlq_init(&q, &c, &kin, DT), MN_ERR_RANGE);
    c = base_cfg();
    c.pos_tol_m = NAN;
    assert_int_equal(mn_posctlq_init(&q, &c, &kin, DT), MN_ERR_NONFINITE);
    /* a layout whose inverse rows are not +-one magnitude per column */
    mn_wheel_geom_t g[MN_WHEEL_COUNT] = {{0.22, 0.25, 0, -0.7, 0.0762}, {0.22, -0.25, 0, 0.785398, 0.0762},
                                         {-0.22, 0.25, 0, 0.785398, 0.0762}, {-0.22, -0.25, 0, -0.785398, 0.0762}};
    mn_kinematics_t odd;
    assert_int_equal(mn_kin_init(&odd, g), MN_OK);
    c = base_cfg();
    assert_int_equal(mn_posctlq_init(&q, &c, &odd, DT), MN_ERR_RANGE);
    assert_memory_equal(&q, &before, sizeof q);

    assert_int_equal(mn_posctlq_init(&q, &c, &kin, DT), MN_OK);
    const mn_pose2d_t start = {0, 0, 0}, goal = {2, 0.5, 0.3};
    assert_int_equal(mn_posctlq_set_path(&q, &start, &goal, 1), MN_OK);
    mn_qpose_t qp;
    to_q(&start, &qp);
    mn_posctlq_output_t o;
    for (int k = 0; k < 30; ++k) {
        assert_int_equal(mn_posctlq_step(&q, &qp, &o), MN_OK);
    }
    before = q;
    const mn_posctlq_output_t o_before = o;

    mn_posctl_config_t bad = c;
    bad.k_heading_per_s = -1;
    assert_int_equal(mn_posctlq_set_config(&q, &bad), MN_ERR_RANGE);
    bad = c;
    bad.wheel_max_radps = 300;
    assert_int_equal(mn_posctlq_set_config(&q, &bad), MN_ERR_RANGE);
    assert_int_equal(mn_posctlq_set_config(NULL, &c), MN_ERR_NULL);
    assert_int_equal(mn_posctlq_set_config(&q, NULL), MN_ERR_NULL);

    mn_pose2d_t wps[MN_POSCTL_MAX_WAYPOINTS + 1];
    memset(wps, 0, sizeof wps);
    assert_int_equal(mn_posctlq_set_path(&q, &start, wps, MN_POSCTL_MAX_WAYPOINTS + 1), MN_ERR_RANGE);
    assert_int_equal(mn_posctlq_set_path(&q, &start, wps, 0), MN_ERR_RANGE);
    assert_int_equal(mn_posctlq_set_path(&q, NULL, wps, 1), MN_ERR_NULL);
    wps[0].x_m = 5000; /* beyond MN_POSCTLQ_COORD_MAX_M */
    assert_int_equal(mn_posctlq_set_path(&q, &start, wps, 1), MN_ERR_RANGE);
    wps[0].x_m = 3000;
    wps[1].x_m = -3000;
    assert_int_equal(mn_posctlq_set_path(&q, &start, wps, 2), MN_ERR_RANGE); /* 9 km of path */
    wps[1].y_m = NAN;
    assert_int_equal(mn_posctlq_set_path(&q, &start, wps, 2), MN_ERR_NONFINITE);

    mn_qpose_t far = qp;
    far.x_q16m = (int32_t)MN_POSCTLQ_COORD_MAX_M * 65536; /* out of range pose */
    assert_int_equal(mn_posctlq_step(&q, &far, &o), MN_ERR_RANGE);
    mn_qpose_t notcs = qp;
    notcs.cos_q14 = 8000; /* cos^2 + sin^2 far from 1 */
    assert_int_equal(mn_posctlq_step(&q, &notcs, &o), MN_ERR_RANGE);
    mn_qpose_t offpath = qp;
    offpath.y_q16m = 600 * 65536; /* 600 m off the segment: beyond the cross-track range */
    assert_int_equal(mn_posctlq_step(&q, &offpath, &o), MN_ERR_RANGE);
    assert_int_equal(mn_posctlq_step(NULL, &qp, &o), MN_ERR_NULL);
    assert_int_equal(mn_posctlq_step(&q, NULL, &o), MN_ERR_NULL);
    assert_int_equal(mn_posctlq_step(&q, &qp, NULL), MN_ERR_NULL);
    assert_memory_equal(&q, &before, sizeof q);
    assert_memory_equal(&o, &o_before, sizeof o);

    mn_pose2d_t ref;
    assert_int_equal(mn_posctlq_reference(NULL, &o, &ref), MN_ERR_NULL);
    assert_int_equal(mn_posctlq_output_to_float(&q, NULL, NULL), MN_ERR_NULL);
}

/* set_config keeps the path and the command and re-derives the stop points (as the float). */
static void test_set_config_keeps_path(void **state)
{
    (void)state;
    mn_posctl_config_t c = base_cfg();
    static mn_posctlq_t q;
    assert_int_equal(mn_posctlq_init(&q, &c, &kin, DT), MN_OK);
    const mn_pose2d_t start = {0, 0, 0};
    const mn_pose2d_t wps[3] = {{1, 0.1, 0}, {2, 0.25, 0.1}, {3, 0.3, 0}};
    assert_int_equal(mn_posctlq_set_path(&q, &start, wps, 3), MN_OK);
    assert_int_equal(q.pc.stop_mask, 4);
    const int32_t to_stop0 = q.to_stop_q16m[0];
    assert_true(fabs(to_stop0 / 65536.0 - (hypot(1, 0.15) + hypot(1, 0.05))) < 1e-4);
    c.corner_max_rad = 0.01; /* every turn is now a corner */
    c.vmax_mps = 0.8;
    assert_int_equal(mn_posctlq_set_config(&q, &c), MN_OK);
    assert_int_equal(q.pc.stop_mask, 7);
    assert_int_equal(q.to_stop_q16m[0], 0);
    assert_int_equal(q.pc.count, 3);
    assert_int_equal(q.along.vmax_q12, (int16_t)(0.8 * 4096 + 0.5));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_diff_straight),
        cmocka_unit_test(test_diff_square_stops),
        cmocka_unit_test(test_diff_polyline_pass_through),
        cmocka_unit_test(test_diff_pure_rotation),
        cmocka_unit_test(test_diff_desaturation),
        cmocka_unit_test(test_diff_late_robot),
        cmocka_unit_test(test_profile_formula),
        cmocka_unit_test(test_heading_profile_formula),
        cmocka_unit_test(test_limits),
        cmocka_unit_test(test_stop_zero_output),
        cmocka_unit_test(test_bad_input_untouched),
        cmocka_unit_test(test_set_config_keeps_path),
    };
    return cmocka_run_group_tests(tests, setup_kin, NULL);
}
