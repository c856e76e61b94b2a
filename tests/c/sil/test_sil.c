/* SIL runner: closed-loop modes reach their goal, same seed -> identical log, different seed ->
 * different log, bad configurations rejected, the links' latency as the baud arithmetic says,
 * a corrupted frame rejected by the receiver's decoder. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <string.h>
#include <math.h>
#include <cmocka.h>

#include "mecanav/sil.h"

enum { CAP = 1201 };
static mns_sim_t sim_a, sim_b;
static mns_log_record_t log_a[CAP], log_b[CAP];

static mns_config_t straight(mns_mode_t mode, double dist_m, double v_mps)
{
    mns_config_t c;
    assert_int_equal(mns_config_default(&c), MN_OK);
    c.mode = mode;
    c.waypoints[0][0] = dist_m;
    c.v_max_mps = v_mps;
    c.duration_s = 12.0;
    return c;
}

static uint32_t run(mns_sim_t *sim, const mns_config_t *c, mns_log_record_t *buf)
{
    assert_int_equal(mns_init(sim, c), MN_OK);
    assert_true(mns_max_records(c) <= CAP);
    uint32_t n = 0;
    assert_int_equal(mns_run(sim, buf, CAP, &n), MN_OK);
    assert_true(mns_finished(sim));
    return n;
}

static void test_closed_loop_modes_reach_the_goal(void **state)
{
    (void)state;
    const mns_mode_t modes[] = {MNS_MODE_SINGLE, MNS_MODE_NESTED, MNS_MODE_NESTED_SLIP_PAPER, MNS_MODE_NESTED_SLIP};
    for (size_t i = 0; i < sizeof modes / sizeof modes[0]; i++) {
        mns_config_t c = straight(modes[i], 1.5, 0.5);
        uint32_t n = run(&sim_a, &c, log_a);
        const mns_log_record_t *r = &log_a[n - 1];
        /* the controller reported arrival and the run ended early (settle time after arrival) */
        assert_true(r->arrived);
        assert_true(r->t_s < c.duration_s - 1.0);
        /* trapezoid 1.5 m at 0.5 m/s, 1 m/s^2: 3.5 s; with the settle time well inside 6 s */
        assert_true(r->t_s > 3.5 && r->t_s < 6.0);
        /* true position within 2 % of the distance of the goal (odometry drift included) */
        double err = hypot(r->x_m - 1.5, r->y_m);
        print_message("mode %d: final error %.4f m at t = %.2f s\n", (int)modes[i], err, r->t_s);
        assert_true(err < 0.03);
        assert_true(fabs(r->theta_rad) < 0.05);
    }
}

static void test_open_loop_drives_for_the_nominal_time(void **state)
{
    (void)state;
    mns_config_t c = straight(MNS_MODE_OPEN, 1.0, 0.5);
    uint32_t n = run(&sim_a, &c, log_a);
    /* nominal time 1.0 m / 0.5 m/s = 2 s, then brake; the run ends settle_s after that */
    assert_true(fabs(sim_a.open_end_s - 2.0) < 1e-12);
    assert_true(fabs(log_a[n - 1].t_s - (2.0 + c.settle_s)) < 0.011);
    /* it goes roughly the right way, without feedback (duty from the nominal motor model) */
    assert_true(log_a[n - 1].x_m > 0.7 && log_a[n - 1].x_m < 1.2);
    /* constant drive: every duty during the drive equals the first one */
    for (uint32_t i = 20; i < 190; i++) {
        assert_true(log_a[i].duty[0] == log_a[20].duty[0]);
    }
}

static void test_same_seed_identical_log_other_seed_different(void **state)
{
    (void)state;
    mns_config_t c = straight(MNS_MODE_NESTED_SLIP, 1.0, 1.0);
    c.duration_s = 3.0;
    c.settle_s = 0;
    uint32_t na = run(&sim_a, &c, log_a);
    uint32_t nb = run(&sim_b, &c, log_b);
    assert_int_equal(na, nb);
    assert_int_equal(na, 301);
    assert_memory_equal(log_a, log_b, na * sizeof log_a[0]);
    c.seed = 2;
    nb = run(&sim_b, &c, log_b);
    assert_int_equal(na, nb);
    assert_true(memcmp(log_a, log_b, na * sizeof log_a[0]) != 0);
    assert_true(log_a[na - 1].x_m != log_b[nb - 1].x_m);
}

static void test_bad_config_rejected(void **state)
{
    (void)state;
    mns_config_t c = straight(MNS_MODE_NESTED, 1.0, 0.5);
    mns_config_t bad = c;
    bad.rpm_hz = 1050; /* not a multiple of 100 Hz */
    assert_int_equal(mns_init(&sim_a, &bad), MN_ERR_RANGE);
    assert_true(mns_finished(&sim_a));
    assert_int_equal(mns_step(&sim_a, NULL), MN_ERR_STATE);
    bad = c;
    bad.plant_hz = 15500;
    assert_int_equal(mns_init(&sim_a, &bad), MN_ERR_RANGE);
    bad = c;
    bad.n_waypoints = 0;
    assert_int_equal(mns_init(&sim_a, &bad), MN_ERR_RANGE);
    bad = c;
    bad.waypoints[0][1] = NAN;
    assert_int_equal(mns_init(&sim_a, &bad), MN_ERR_NONFINITE);
    bad = c;
    bad.mode = MNS_MODE_COUNT;
    assert_int_equal(mns_init(&sim_a, &bad), MN_ERR_RANGE);
    bad = c;
    bad.v_max_mps = -1; /* refused by the position controller */
    assert_int_equal(mns_init(&sim_a, &bad), MN_ERR_RANGE);
    assert_int_equal(mns_init(NULL, &c), MN_ERR_NULL);
    assert_int_equal(mns_config_default(NULL), MN_ERR_NULL);
    assert_int_equal(mns_max_records(&c), 1201);
}

static void test_link_latency_in_the_running_sim(void **state)
{
    (void)state;
    mns_config_t c = straight(MNS_MODE_NESTED, 1.0, 0.5);
    assert_int_equal(mns_init(&sim_a, &c), MN_OK);
    /* the master's first setpoint frame (sent at tick 0) lasts its bytes * 11 / baud; the slave
     * takes it at its first RPM tick at or after that, i.e. ceil(ticks / ticks_per_rpm) RPM ticks */
    uint8_t buf[MNS_FRAME_MAX_BYTES];
    uint16_t len = 0;
    assert_int_equal(mns_step(&sim_a, NULL), MN_OK);
    assert_int_equal(sim_a.slave[0].frames_ok, 1);
    assert_int_equal(sim_a.down[0].frames_sent, 1);
    uint64_t bytes = sim_a.down[0].bytes_sent;
    double arrive_s = (double)bytes * 11.0 / 115200.0;
    assert_true(arrive_s > 0.001 && arrive_s < 0.002); /* so the slave replied at its tick at 2 ms */
    assert_int_equal(sim_a.up[0].frames_sent, 1);
    /* the reply reached the master's queue and is taken at the master's next tick */
    assert_int_equal(sim_a.master.frames_ok, 0);
    assert_int_equal(mns_step(&sim_a, NULL), MN_OK);
    assert_int_equal(sim_a.master.frames_ok, 2);
    (void)buf;
    (void)len;
}

static void test_corrupted_frame_rejected_by_the_slave(void **state)
{
    (void)state;
    mns_config_t c = straight(MNS_MODE_NESTED, 1.0, 0.5);
    assert_int_equal(mns_init(&sim_a, &c), MN_OK);
    assert_int_equal(mns_step(&sim_a, NULL), MN_OK);
    /* a frame with a flipped bit on the master -> slave 0 line: the slave's decoder rejects it
     * (CRC), counts it, keeps its last setpoints, and the run goes on */
    uint8_t junk[17] = {0x05, 0x01, 0x01, 0x07, 0x09, 0x11, 0x22, 0x33, 0x44, 0x55, 0x66, 0x77, 0x12, 0x13, 0x14, 0x15, 0x00};
    assert_int_equal(mns_uart_send(&sim_a.down[0], sim_a.tick, junk, sizeof junk), MN_OK);
    uint32_t ok_before = sim_a.slave[0].frames_ok;
    assert_int_equal(mns_step(&sim_a, NULL), MN_OK);
    assert_int_equal(sim_a.slave[0].frames_bad, 1);
    assert_int_equal(sim_a.slave[0].frames_ok, ok_before + 1); /* the master's next frame still arrived */
    uint32_t n = 0;
    assert_int_equal(mns_run(&sim_a, log_a, CAP, &n), MN_OK);
    assert_true(log_a[n - 1].arrived);
}

static void test_external_chassis_command(void **state)
{
    (void)state;
    mns_config_t c = straight(MNS_MODE_NESTED, 1.0, 0.5);
    c.duration_s = 2.0;
    assert_int_equal(mns_init(&sim_a, &c), MN_OK);
    mn_chassis_speeds_t cmd = {0.0, 0.3, 0.0}; /* strafe left instead of the route */
    assert_int_equal(mns_set_chassis_command(&sim_a, &cmd), MN_OK);
    uint32_t n = 0;
    assert_int_equal(mns_run(&sim_a, log_a, CAP, &n), MN_OK);
    const mns_log_record_t *r = &log_a[n - 1];
    assert_true(r->y_m > 0.4 && fabs(r->x_m) < 0.05);
    mn_chassis_speeds_t nan_cmd = {NAN, 0, 0};
    c.mode = MNS_MODE_NESTED;
    assert_int_equal(mns_init(&sim_a, &c), MN_OK);
    assert_int_equal(mns_set_chassis_command(&sim_a, &nan_cmd), MN_ERR_NONFINITE);
    c.mode = MNS_MODE_OPEN;
    assert_int_equal(mns_init(&sim_a, &c), MN_OK);
    assert_int_equal(mns_set_chassis_command(&sim_a, &cmd), MN_ERR_STATE);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_closed_loop_modes_reach_the_goal),
        cmocka_unit_test(test_open_loop_drives_for_the_nominal_time),
        cmocka_unit_test(test_same_seed_identical_log_other_seed_different),
        cmocka_unit_test(test_bad_config_rejected),
        cmocka_unit_test(test_link_latency_in_the_running_sim),
        cmocka_unit_test(test_corrupted_frame_rejected_by_the_slave),
        cmocka_unit_test(test_external_chassis_command),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
