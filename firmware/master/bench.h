/*
 * firmware/master/bench.h - start-up script of the cycle-measurement build (master-bench.elf,
 * built with -DFW_BENCH; `make cycles`). Same firmware, plus: a goal 100 m ahead is set on tick
 * 20 (after the first slave statuses), and from there the odometry mode rotates every
 * FW_BENCH_TICKS_PER_MODE ticks (a START in the next mode restarts the path), published in
 * fw_bench_mode so that the harness can bin each position-loop iteration by mode.
 * Included once, by master.c only.
 */
#ifndef FW_MASTER_BENCH_H
#define FW_MASTER_BENCH_H

enum { FW_BENCH_TICKS_PER_MODE = 100 };

volatile uint8_t fw_bench_mode;

static void bench_tick(void)
{
    static uint16_t n;
    static mn_proto_msg_t c;
    if (n == 20) { /* after the first slave statuses */
        c.type = MN_MSG_HOST_SET_GOAL;
        c.u.set_goal.goal = (mn_pose2d_t){100.0f, 0, 0};
        (void)host_command(&c);
    }
    if (n >= 20 && (n - 20u) % FW_BENCH_TICKS_PER_MODE == 0) {
        c.type = MN_MSG_HOST_START; /* restarts the path from the current pose in the new mode */
        c.u.start.odom_mode = (uint8_t)(((n - 20u) / FW_BENCH_TICKS_PER_MODE) % MN_ODOM_MODE_COUNT);
        (void)host_command(&c);
        fw_bench_mode = c.u.start.odom_mode;
    }
    n++;
}

#endif /* FW_MASTER_BENCH_H */
