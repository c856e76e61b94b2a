/*
 * firmware/master/bench.h - start-up script of the cycle-measurement build (master-bench.elf,
 * built with -DFW_BENCH; `make cycles`). Same firmware, plus: a goal 100 m ahead is set on the
 * first tick, and the odometry mode rotates every FW_BENCH_TICKS_PER_MODE ticks, published in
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
    if (n % FW_BENCH_TICKS_PER_MODE == 0) {
        fw_host_cmd_t c = {FW_HOST_ODOM_MODE, (uint8_t)((n / FW_BENCH_TICKS_PER_MODE) % MN_ODOM_MODE_COUNT), 0, 0, 0, 0};
        host_command(&c);
        fw_bench_mode = c.index;
    }
    if (n == 20) { /* after the first slave statuses */
        fw_host_cmd_t c = {FW_HOST_GOAL, 0, 1, 100.0f, 0, 0};
        host_command(&c);
    }
    n++;
}

#endif /* FW_MASTER_BENCH_H */
