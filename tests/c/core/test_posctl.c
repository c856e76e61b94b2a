/* Position controller: closed loop on a perfect-integrator robot (the pose integrates the
 * commanded robot-frame chassis speeds exactly), profile limits checked with independent
 * arithmetic, heading, waypoint order, cross-track, desaturation and bad input. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <string.h>
#include <math.h>
#include <cmocka.h>

#include "mecanav/kinematics.h"
#include "mecanav/posctl.h"

#include "posctl_fixture.h"

/* Exact integration of a constant robot-frame twist over dt (arc), written out here. */
static void integrate(mn_pose2d_t *p, const mn_chassis_speeds_t *v, double dt)
{
    double th = p->theta_rad, w = v->omega_radps, dth = w * dt;
    double fx, fy; /* displacement in the frame of the pose at the start of the step */
    if (fabs(dth) < 1e-9) {
        fx = v->vx_mps * dt;
        fy = v->vy_mps * dt;
    } else {
        double s = sin(dth) / w, c = (1 - cos(dth)) / w;
        fx = v->vx_mps * s - v->vy_mps * c;
        fy = v->vx_mps * c + v->vy_mps * s;
    }
    p->x_m += cos(th) * fx - sin(th) * fy;
    p->y_m += sin(th) * fx + cos(th) * fy;
    p->theta_rad = th + dth;
}

typedef struct {
    double max_speed, max_accel, max_omega, max_alpha;
    double t_arrive;
    double max_x_m;
    int steps;
    mn_posctl_output_t last;
} run_stats_t;

/* Closed loop until arrival (+ hold_s more seconds) or t_max. Field-frame speeds of the
 * perfect robot are recovered from the chassis command to check the limits. */
static run_stats_t run(mn_posctl_t *pc, mn_pose2d_t *p, double dt, double t_max, double hold_s)
{
    run_stats_t r;
    memset(&r, 0, sizeof r);
    r.t_arrive = -1;
    double pvx = pc->vfx_mps, pvy = pc->vfy_mps, pw = pc->omega_radps;
    for (double t = 0; t < t_max; t += dt) {
        mn_posctl_output_t o;
        assert_int_equal(mn_posctl_step(pc, p, dt, &o), MN_OK);
        double th = p->theta_rad;
        double vx = cos(th) * o.chassis.vx_mps - sin(th) * o.chassis.vy_mps;
        double vy = sin(th) * o.chassis.vx_mps + cos(th) * o.chassis.vy_mps;
        r.max_speed = fmax(r.max_speed, hypot(vx, vy));
        r.max_accel = fmax(r.max_accel, hypot(vx - pvx, vy - pvy) / dt);
        r.max_omega = fmax(r.max_omega, fabs(o.chassis.omega_radps));
        r.max_alpha = fmax(r.max_alpha, fabs(o.chassis.omega_radps - pw) / dt);
        pvx = vx;
        pvy = vy;
        pw = o.chassis.omega_radps;
        integrate(p, &o.chassis, dt);
        r.max_x_m = fmax(r.max_x_m, p->x_m);
        r.steps++;
        r.last = o;
        if (o.arrived && r.t_arrive < 0) {
            r.t_arrive = t + dt;
        }
        if (r.t_arrive >= 0 && t + dt >= r.t_arrive + hold_s) {
            break;
        }
    }
    return r;
}

static double wrap(double a) { return atan2(sin(a), cos(a)); }

static void test_config_and_bad_input(void **state)
{
    (void)state;
    mn_posctl_t pc;
    memset(&pc, 0, sizeof pc);
    mn_posctl_config_t c = base_cfg();
    assert_int_equal(mn_posctl_init(NULL, &c, &kin), MN_ERR_NULL);
    assert_int_equal(mn_posctl_init(&pc, NULL, &kin), MN_ERR_NULL);
    assert_int_equal(mn_posctl_init(&pc, &c, NULL), MN_ERR_NULL);
    c.vmax_mps = 0;
    assert_int_equal(mn_posctl_init(&pc, &c, &kin), MN_ERR_RANGE);
    c = base_cfg();
    c.amax_mps2 = NAN;
    assert_int_equal(mn_posctl_init(&pc, &c, &kin), MN_ERR_NONFINITE);
    c = base_cfg();
    c.corner_max_rad = 4;
    assert_int_equal(mn_posctl_init(&pc, &c, &kin), MN_ERR_RANGE);
    c = base_cfg();
    c.k_cross_per_s = -1;
    assert_int_equal(mn_posctl_check_config(&c), MN_ERR_RANGE);

    c = base_cfg();
    assert_int_equal(mn_posctl_init(&pc, &c, &kin), MN_OK);
    mn_posctl_config_t bad = c;
    bad.pos_tol_m = INFINITY;
    assert_int_equal(mn_posctl_set_config(&pc, &bad), MN_ERR_NONFINITE);
    assert_memory_equal(&pc.cfg, &c, sizeof c);

    mn_pose2d_t cur = {0, 0, 0}, wps[MN_POSCTL_MAX_WAYPOINTS + 1];
    memset(wps, 0, sizeof wps);
    wps[0].x_m = 1;
    assert_int_equal(mn_posctl_set_path(&pc, &cur, wps, 0), MN_ERR_RANGE);
    assert_int_equal(mn_posctl_set_path(&pc, &cur, wps, MN_POSCTL_MAX_WAYPOINTS + 1), MN_ERR_RANGE);
    assert_int_equal(mn_posctl_set_path(&pc, NULL, wps, 1), MN_ERR_NULL);
    wps[1].y_m = NAN;
    assert_int_equal(mn_posctl_set_path(&pc, &cur, wps, 2), MN_ERR_NONFINITE);
    wps[1].y_m = 0;
    assert_int_equal(mn_posctl_set_goal(&pc, &cur, wps), MN_OK);

    mn_posctl_output_t o;
    assert_int_equal(mn_posctl_step(&pc, &cur, 0.01, &o), MN_OK);
    mn_posctl_t before = pc;
    mn_posctl_output_t o_before = o;
    mn_pose2d_t nanpose = {0, NAN, 0};
    assert_int_equal(mn_posctl_step(&pc, &nanpose, 0.01, &o), MN_ERR_NONFINITE);
    assert_int_equal(mn_posctl_step(&pc, &cur, 0, &o), MN_ERR_RANGE);
    assert_int_equal(mn_posctl_step(&pc, &cur, -0.01, &o), MN_ERR_RANGE);
    assert_int_equal(mn_posctl_step(&pc, &cur, INFINITY, &o), MN_ERR_NONFINITE);
    assert_int_equal(mn_posctl_step(&pc, NULL, 0.01, &o), MN_ERR_NULL);
    assert_int_equal(mn_posctl_step(&pc, &cur, 0.01, NULL), MN_ERR_NULL);
    assert_memory_equal(&pc, &before, sizeof pc);
    assert_memory_equal(&o, &o_before, sizeof o);
}

/* Straight 3 m run, vmax 1, amax 0.5, k_pos 3: trapezoid up, cruise, braking profile down. */
static void test_straight_trapezoid(void **state)
{
    (void)state;
    mn_posctl_t pc;
    mn_posctl_config_t c = base_cfg();
    assert_int_equal(mn_posctl_init(&pc, &c, &kin), MN_OK);
    mn_pose2d_t p = {0, 0, 0}, goal = {3, 0, 0};
    assert_int_equal(mn_posctl_set_goal(&pc, &p, &goal), MN_OK);
    const double dt = 0.01;
    run_stats_t r = run(&pc, &p, dt, 20, 1.0);
    assert_true(r.t_arrive > 0);
    assert_true(r.max_x_m <= 3 + c.pos_tol_m); /* no overshoot beyond the tolerance */
    assert_true(hypot(p.x_m - 3, p.y_m) <= c.pos_tol_m);
    assert_true(r.max_speed <= 1.0 + 1e-9);
    assert_true(r.max_speed >= 0.999); /* it did cruise at vmax */
    assert_true(r.max_accel <= 0.5 + 1e-6);
    /* Ideal profile to within the 1 cm tolerance, by hand (posctl.h: P(x) = k x up to
     * x1 = a / k^2 = 0.0556 m, sqrt(2 a x - (a / k)^2) beyond, a = 0.5, k = 3):
     * 2 s up (1 m); cruise until P(d) = vmax, d = (1 + (a / k)^2) / (2 a) = 1.0278 m, i.e. for
     * 3 - 1 - 1.0278 = 0.9722 m (0.9722 s); the square-root piece decelerates at exactly a, from
     * 1 m/s to P(x1) = a / k = 0.1667 m/s in 1.6667 s; the linear piece x(t) = x1 e^(-k t) reaches
     * 0.01 m after ln(5.556) / 3 = 0.5716 s. Total 5.2105 s. The discrete loop may lead by a few
     * steps; arriving much sooner would break a limit, much later means the profile is not
     * followed. */
    const double t_hand = 2.0 + 0.97222 + 1.66667 + log((0.5 / 9.0) / 0.01) / 3.0;
    assert_true(r.t_arrive >= t_hand - 5 * dt);
    assert_true(r.t_arrive <= t_hand + 0.3);
    /* Holding after arrival: still at the goal and nearly at rest. */
    assert_true(r.last.arrived);
    assert_true(fabs(r.last.chassis.vx_mps) < 0.05);
}

/* Short move: no cruise. Accelerating at a from rest covers v^2 / (2 a); the braking profile
 * P(d)^2 = 2 a d - (a / k)^2 with d = L - v^2 / (2 a) meets it at v^2 = a L - (a / k)^2 / 2:
 * sqrt(0.25 - 0.0139) = 0.4859 m/s (a = 0.5, L = 0.5, k = 3). */
static void test_triangle_profile_peak(void **state)
{
    (void)state;
    mn_posctl_t pc;
    mn_posctl_config_t c = base_cfg();
    assert_int_equal(mn_posctl_init(&pc, &c, &kin), MN_OK);
    mn_pose2d_t p = {1, 2, 0}, goal = {1, 2.5, 0}; /* sideways, y only */
    assert_int_equal(mn_posctl_set_goal(&pc, &p, &goal), MN_OK);
    run_stats_t r = run(&pc, &p, 0.005, 10, 0.2);
    assert_true(r.t_arrive > 0);
    const double v_peak = sqrt(0.5 * 0.5 - (0.5 / 3.0) * (0.5 / 3.0) / 2.0);
    assert_true(r.max_speed <= v_peak + 0.01);
    assert_true(r.max_speed >= v_peak - 0.01);
    assert_true(r.max_accel <= 0.5 + 1e-6);
    assert_true(hypot(p.x_m - 1, p.y_m - 2.5) <= c.pos_tol_m);
}

static void test_heading_converges(void **state)
{
    (void)state;
    mn_posctl_t pc;
    mn_posctl_config_t c = base_cfg();
    assert_int_equal(mn_posctl_init(&pc, &c, &kin), MN_OK);
    mn_pose2d_t p = {0, 0, 3.0}, goal = {0, 0, -2.5}; /* shortest way: +0.78 rad through pi */
    assert_int_equal(mn_posctl_set_goal(&pc, &p, &goal), MN_OK);
    run_stats_t r = run(&pc, &p, 0.01, 10, 0.5);
    assert_true(r.t_arrive > 0);
    assert_true(fabs(wrap(p.theta_rad - (-2.5))) <= c.heading_tol_rad);
    assert_true(r.max_omega <= c.omega_max_radps + 1e-9);
    assert_true(r.max_alpha <= c.alpha_max_radps2 + 1e-6);
    assert_true(p.theta_rad > 3.0); /* went the short way (counter-clockwise through pi) */
    assert_true(hypot(p.x_m, p.y_m) <= c.pos_tol_m);
}

/* Translation and rotation together from a rotated start: the field-to-robot conversion. */
static void test_pose_with_rotation(void **state)
{
    (void)state;
    mn_posctl_t pc;
    mn_posctl_config_t c = base_cfg();
    assert_int_equal(mn_posctl_init(&pc, &c, &kin), MN_OK);
    mn_pose2d_t p = {0.5, -0.5, 1.2}, goal = {-1.0, 1.5, -0.7};
    assert_int_equal(mn_posctl_set_goal(&pc, &p, &goal), MN_OK);
    run_stats_t r = run(&pc, &p, 0.01, 20, 0.5);
    assert_true(r.t_arrive > 0);
    assert_true(hypot(p.x_m + 1.0, p.y_m - 1.5) <= c.pos_tol_m);
    assert_true(fabs(wrap(p.theta_rad + 0.7)) <= c.heading_tol_rad);
    assert_true(r.max_speed <= c.vmax_mps + 1e-9);
    assert_true(r.max_accel <= c.amax_mps2 + 1e-6);
}

/* A square with 90-degree corners (stop points) and collinear pass-through points. */
static void test_waypoints_in_order(void **state)
{
    (void)state;
    mn_posctl_t pc;
    mn_posctl_config_t c = base_cfg();
    assert_int_equal(mn_posctl_init(&pc, &c, &kin), MN_OK);
    mn_pose2d_t p = {0, 0, 0};
    const mn_pose2d_t wps[] = {{0.5, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, {0, 0, 0}};
    assert_int_equal(mn_posctl_set_path(&pc, &p, wps, 5), MN_OK);
    assert_int_equal(pc.stop_mask, 0x1e); /* wp 0 is collinear, wp 1..4 are corners/end */
    const double dt = 0.01;
    int idx = 0;
    double min_dist[5] = {9, 9, 9, 9, 9};
    double speed_at_wp0 = -1;
    int arrived = 0;
    for (int k = 0; k < 3000 && !arrived; ++k) {
        mn_posctl_output_t o;
        assert_int_equal(mn_posctl_step(&pc, &p, dt, &o), MN_OK);
        assert_true(o.target_index >= idx); /* never goes back */
        idx = o.target_index;
        for (int w = 0; w < 5; ++w) {
            min_dist[w] = fmin(min_dist[w], hypot(p.x_m - wps[w].x_m, p.y_m - wps[w].y_m));
        }
        if (idx == 0 && speed_at_wp0 < 0 && p.x_m >= 0.49) {
            speed_at_wp0 = hypot(o.chassis.vx_mps, o.chassis.vy_mps);
        }
        integrate(&p, &o.chassis, dt);
        arrived = o.arrived;
        if (o.target_index >= 2 && o.target_index <= 4) {
            /* while on segment i the robot already reached every earlier stop point */
            assert_true(min_dist[o.target_index - 1] <= c.pos_tol_m + 1e-12);
        }
    }
    assert_true(arrived);
    for (int w = 1; w < 5; ++w) {
        assert_true(min_dist[w] <= c.pos_tol_m + 1e-12);
    }
    /* the pass-through point is not a stop: speed there follows the trapezoid to the corner
     * at x = 1 (0.5 m away, braking at 0.5 m/s^2 allows sqrt(2*0.5*0.5) = 0.707 m/s). */
    assert_true(speed_at_wp0 > 0.6);
}

static void test_cross_track_correction(void **state)
{
    (void)state;
    mn_posctl_t pc;
    mn_posctl_config_t c = base_cfg();
    assert_int_equal(mn_posctl_init(&pc, &c, &kin), MN_OK);
    mn_pose2d_t p = {0, 0, 0}, goal = {4, 0, 0};
    assert_int_equal(mn_posctl_set_goal(&pc, &p, &goal), MN_OK);
    p.y_m = 0.1; /* pushed sideways right after the path was set */
    double c_prev = 0.1;
    for (int k = 0; k < 150; ++k) {
        mn_posctl_output_t o;
        assert_int_equal(mn_posctl_step(&pc, &p, 0.01, &o), MN_OK);
        assert_true(fabs(o.cross_m - p.y_m) < 1e-12);
        assert_true(fabs(o.cross_m) <= c_prev + 1e-12); /* monotone decay */
        c_prev = fabs(o.cross_m);
        integrate(&p, &o.chassis, 0.01);
    }
    /* k_cross = 2/s: exponential decay once the cross-track speed has ramped in at amax
     * (0.2 m/s in 0.4 s): allow 0.5 s for that, then 1 s of e^-2t. */
    assert_true(fabs(p.y_m) < 0.1 * exp(-2.0));
}

static void test_wheels_and_desaturation(void **state)
{
    (void)state;
    mn_posctl_t pc;
    mn_posctl_config_t c = base_cfg();
    c.vmax_mps = 3.0;
    c.amax_mps2 = 100; /* reach the cap in a step or two */
    c.wheel_max_radps = 20.0; /* 1.52 m/s at r = 0.0762 */
    assert_int_equal(mn_posctl_init(&pc, &c, &kin), MN_OK);
    mn_pose2d_t p = {0, 0, 0}, goal = {10, 0, 0};
    assert_int_equal(mn_posctl_set_goal(&pc, &p, &goal), MN_OK);
    mn_posctl_output_t o;
    for (int k = 0; k < 20; ++k) {
        assert_int_equal(mn_posctl_step(&pc, &p, 0.01, &o), MN_OK);
    }
    assert_true(o.desaturated);
    for (int w = 0; w < 4; ++w) {
        assert_true(fabs(o.wheels.w_radps[w]) <= 20.0 + 1e-9);
        assert_true(fabs(o.wheel_rpm[w] - o.wheels.w_radps[w] * 60.0 / (2 * 3.14159265358979323846)) < 1e-9);
    }
    /* Straight ahead: every wheel at the limit, vx = 20 * r. X-layout wheel equations. */
    assert_true(fabs(o.chassis.vx_mps - 20.0 * RW) < 1e-9);
    const double vx = o.chassis.vx_mps, vy = o.chassis.vy_mps, w = o.chassis.omega_radps;
    assert_true(fabs(o.wheels.w_radps[0] - (vx - vy - (LX + LY) * w) / RW) < 1e-9);
    assert_true(fabs(o.wheels.w_radps[1] - (vx + vy + (LX + LY) * w) / RW) < 1e-9);
    assert_true(fabs(o.wheels.w_radps[2] - (vx + vy - (LX + LY) * w) / RW) < 1e-9);
    assert_true(fabs(o.wheels.w_radps[3] - (vx - vy + (LX + LY) * w) / RW) < 1e-9);
    /* the stored command was scaled too: the next step is limited from what was sent */
    assert_true(fabs(pc.vfx_mps - 20.0 * RW) < 1e-9);
}

/* A robot that follows its command a little late: its field-frame velocity is a first-order lag
 * (time constant tau) of the command, integrated exactly over 1 ms substeps, and the controller
 * sees the pose one loop tick old (odometry from the previous tick's counts). Straight 3 m at
 * 1.5 m/s, a = 2 m/s^2, k = 4 /s, as in the SIL. Independent bound: near the goal the loop is the
 * linear law v = k d through the lag, which for k tau_total < 1/4 is overdamped (real roots of
 * tau s^2 + s + k = 0) and cannot cross the goal; on the square-root piece the profile never asks
 * for more deceleration than a, so the rate limit does not cut the feedback. The robot must not
 * pass the goal by more than 1 mm (a braking profile that uses all of a overshoots by about
 * v tau_total, here ~2 cm). */
static double lagged_run(double tau_s, double *t_arrive, double *heading_over)
{
    mn_posctl_t pc;
    mn_posctl_config_t c = base_cfg();
    c.vmax_mps = 1.5;
    c.amax_mps2 = 2.0;
    c.k_pos_per_s = 4.0;
    c.pos_tol_m = 0.02;
    assert_int_equal(mn_posctl_init(&pc, &c, &kin), MN_OK);
    mn_pose2d_t p = {0, 0, 0}, seen = p, goal = {3, 0, 1.0}; /* and turn by 1 rad */
    assert_int_equal(mn_posctl_set_goal(&pc, &p, &goal), MN_OK);
    const double dt = 0.01, h = 0.001, e = exp(-h / tau_s);
    double vx = 0, vy = 0, wz = 0, max_x = 0, max_th = 0;
    *t_arrive = -1;
    for (int k = 0; k < 600; ++k) {
        mn_posctl_output_t o;
        assert_int_equal(mn_posctl_step(&pc, &seen, dt, &o), MN_OK);
        if (o.arrived && *t_arrive < 0) {
            *t_arrive = k * dt;
        }
        seen = p; /* the next step sees the pose of this tick */
        /* field-frame command at this heading (the robot turns slowly against the 1 ms substep) */
        const double th = p.theta_rad;
        const double ux = cos(th) * o.chassis.vx_mps - sin(th) * o.chassis.vy_mps;
        const double uy = sin(th) * o.chassis.vx_mps + cos(th) * o.chassis.vy_mps;
        const double uw = o.chassis.omega_radps;
        for (int j = 0; j < 10; ++j) {
            /* exact over h for a constant input: v -> u + (v - u) e, x += u h + (v - u) tau (1 - e) */
            p.x_m += ux * h + (vx - ux) * tau_s * (1 - e);
            p.y_m += uy * h + (vy - uy) * tau_s * (1 - e);
            p.theta_rad += uw * h + (wz - uw) * tau_s * (1 - e);
            vx = ux + (vx - ux) * e;
            vy = uy + (vy - uy) * e;
            wz = uw + (wz - uw) * e;
            max_x = fmax(max_x, p.x_m);
            max_th = fmax(max_th, p.theta_rad);
        }
    }
    assert_true(fabs(p.x_m - 3) <= c.pos_tol_m && fabs(p.y_m) <= c.pos_tol_m);
    assert_true(fabs(p.theta_rad - 1.0) <= c.heading_tol_rad);
    *heading_over = max_th - 1.0;
    return max_x - 3;
}

static void test_no_overshoot_with_lag(void **state)
{
    (void)state;
    const double taus[] = {0.002, 0.005, 0.01, 0.02};
    for (size_t i = 0; i < sizeof taus / sizeof taus[0]; ++i) {
        double t_arrive, th_over;
        /* k (tau + one tick of pose age + half a tick of hold) <= 4 * 0.035 = 0.14 < 1/4, for the
         * position and (k_heading 4 /s, alpha 4 rad/s^2, omega 2 rad/s) for the heading */
        const double over = lagged_run(taus[i], &t_arrive, &th_over);
        assert_true(over <= 0.001);
        assert_true(th_over <= 0.001);
        assert_true(t_arrive > 0);
    }
}

/* mn_posctl_step_cs with cos/sin from libm gives what mn_posctl_step gives (same law, the
 * controller's own trig replaced); a pair that is not (cos, sin) or not finite is rejected with
 * the state and the output unchanged. */
static void test_step_with_given_cos_sin(void **state)
{
    (void)state;
    mn_posctl_t a, b;
    mn_posctl_config_t c = base_cfg();
    assert_int_equal(mn_posctl_init(&a, &c, &kin), MN_OK);
    mn_pose2d_t p = {0.2, -0.1, 0.4}, q = p;
    const mn_pose2d_t wps[2] = {{2, 1, 1.2}, {2, 2, -0.5}};
    assert_int_equal(mn_posctl_set_path(&a, &p, wps, 2), MN_OK);
    b = a;
    for (int k = 0; k < 400; ++k) {
        mn_posctl_output_t oa, ob;
        assert_int_equal(mn_posctl_step(&a, &p, 0.01, &oa), MN_OK);
        assert_int_equal(mn_posctl_step_cs(&b, &q, cos(q.theta_rad), sin(q.theta_rad), 0.01, &ob), MN_OK);
        assert_true(fabs(oa.chassis.vx_mps - ob.chassis.vx_mps) < 1e-12);
        assert_true(fabs(oa.chassis.vy_mps - ob.chassis.vy_mps) < 1e-12);
        assert_true(fabs(oa.chassis.omega_radps - ob.chassis.omega_radps) < 1e-12);
        for (int w = 0; w < 4; ++w) {
            assert_true(fabs(oa.wheels.w_radps[w] - ob.wheels.w_radps[w]) < 1e-10);
        }
        assert_int_equal(oa.target_index, ob.target_index);
        assert_int_equal(oa.mode, ob.mode);
        integrate(&p, &oa.chassis, 0.01);
        integrate(&q, &ob.chassis, 0.01);
    }
    mn_posctl_output_t o, o_before;
    assert_int_equal(mn_posctl_step_cs(&b, &q, cos(q.theta_rad), sin(q.theta_rad), 0.01, &o), MN_OK);
    o_before = o;
    const mn_posctl_t before = b;
    assert_int_equal(mn_posctl_step_cs(&b, &q, 0.5, 0.5, 0.01, &o), MN_ERR_RANGE); /* norm 0.5 */
    assert_int_equal(mn_posctl_step_cs(&b, &q, 1.0, 0.3, 0.01, &o), MN_ERR_RANGE); /* norm 1.09 */
    assert_int_equal(mn_posctl_step_cs(&b, &q, NAN, 0.0, 0.01, &o), MN_ERR_NONFINITE);
    assert_int_equal(mn_posctl_step_cs(&b, &q, 1.0, INFINITY, 0.01, &o), MN_ERR_NONFINITE);
    assert_int_equal(mn_posctl_step_cs(NULL, &q, 1.0, 0.0, 0.01, &o), MN_ERR_NULL);
    assert_int_equal(mn_posctl_step_cs(&b, &q, 1.0, 0.0, 0.0, &o), MN_ERR_RANGE);
    assert_memory_equal(&b, &before, sizeof b);
    assert_memory_equal(&o, &o_before, sizeof o);
}

/* The along-track target against the law written out here: min(vmax, k d) up to d = a / k^2,
 * min(vmax, sqrt(2 a d - (a / k)^2)) beyond. A step of dt = 1000 s makes the rate limit
 * a dt larger than any change, so the first command is the target itself. Two configurations:
 * vmax above a / k (cruise reached on the square-root piece) and below it (on the linear piece). */
static void test_profile_matches_law(void **state)
{
    (void)state;
    const double cfgs[2][3] = {{1.5, 2.0, 4.0}, {0.3, 2.0, 4.0}}; /* vmax, a, k: a / k = 0.5 */
    const double ds[] = {0.001, 0.02, 0.05, 0.1, 0.124, 0.125, 0.126, 0.2, 0.3, 0.5, 0.6, 0.625, 0.7, 2.0, 7.0};
    for (int j = 0; j < 2; ++j) {
        for (size_t i = 0; i < sizeof ds / sizeof ds[0]; ++i) {
            mn_posctl_t pc;
            mn_posctl_config_t c = base_cfg();
            c.vmax_mps = cfgs[j][0];
            c.amax_mps2 = cfgs[j][1];
            c.k_pos_per_s = cfgs[j][2];
            c.pos_tol_m = 1e-4;
            assert_int_equal(mn_posctl_init(&pc, &c, &kin), MN_OK);
            mn_pose2d_t p = {0, 0, 0}, goal = {ds[i], 0, 0};
            assert_int_equal(mn_posctl_set_goal(&pc, &p, &goal), MN_OK);
            mn_posctl_output_t o;
            assert_int_equal(mn_posctl_step(&pc, &p, 1000.0, &o), MN_OK);
            const double a = c.amax_mps2, k = c.k_pos_per_s, d = ds[i];
            const double law = d <= a / (k * k) ? k * d : sqrt(2 * a * d - (a / k) * (a / k));
            const double want = fmin(c.vmax_mps, law);
            assert_true(fabs(o.chassis.vx_mps - want) < 1e-9);
            assert_true(fabs(o.chassis.vy_mps) < 1e-12);
        }
    }
}

static void test_stop_gives_zero(void **state)
{
    (void)state;
    mn_posctl_t pc;
    mn_posctl_config_t c = base_cfg();
    assert_int_equal(mn_posctl_init(&pc, &c, &kin), MN_OK);
    mn_pose2d_t p = {0, 0, 0}, goal = {1, 1, 1};
    mn_posctl_output_t o;
    /* idle before any path */
    assert_int_equal(mn_posctl_step(&pc, &p, 0.01, &o), MN_OK);
    assert_int_equal(o.mode, MN_POSCTL_IDLE);
    assert_int_equal(mn_posctl_set_goal(&pc, &p, &goal), MN_OK);
    for (int k = 0; k < 50; ++k) {
        assert_int_equal(mn_posctl_step(&pc, &p, 0.01, &o), MN_OK);
        integrate(&p, &o.chassis, 0.01);
    }
    assert_true(fabs(o.chassis.vx_mps) + fabs(o.chassis.vy_mps) > 0.1);
    assert_int_equal(mn_posctl_stop(&pc), MN_OK);
    assert_int_equal(mn_posctl_step(&pc, &p, 0.01, &o), MN_OK);
    assert_int_equal(o.mode, MN_POSCTL_IDLE);
    assert_false(o.arrived);
    for (int w = 0; w < 4; ++w) {
        assert_true(o.wheels.w_radps[w] == 0);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_config_and_bad_input),
        cmocka_unit_test(test_straight_trapezoid),
        cmocka_unit_test(test_triangle_profile_peak),
        cmocka_unit_test(test_heading_converges),
        cmocka_unit_test(test_pose_with_rotation),
        cmocka_unit_test(test_waypoints_in_order),
        cmocka_unit_test(test_cross_track_correction),
        cmocka_unit_test(test_wheels_and_desaturation),
        cmocka_unit_test(test_stop_gives_zero),
        cmocka_unit_test(test_no_overshoot_with_lag),
        cmocka_unit_test(test_step_with_given_cos_sin),
        cmocka_unit_test(test_profile_matches_law),
    };
    return cmocka_run_group_tests(tests, setup_kin, NULL);
}
