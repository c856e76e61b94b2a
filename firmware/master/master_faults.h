/*
 * firmware/master/master_faults.h - how the master tolerates bad gyro frames and a lossy slave
 * link (docs/firmware.md, "Faults"). Kept apart from master_config.h (robot constants and gains).
 */
#ifndef FW_MASTER_FAULTS_H
#define FW_MASTER_FAULTS_H

/* Gyro frames. A rejected (parity, status, fault bits) or missing frame is dropped and counted;
 * the start-up calibration averages MST_GYRO_CAL_TICKS accepted readings and tolerates up to
 * MST_GYRO_CAL_BAD_MAX dropped frames in its window (10 % of the <= 111 frames of a window that
 * collects 100 readings); one more restarts the window and START is refused with
 * MN_START_GYRO_BAD_RATE until a window passes. After the calibration START is refused while the
 * last MST_GYRO_RATE_WINDOW frames hold more than MST_GYRO_BAD_MAX_PERMILLE rejected ones, or
 * while MST_GYRO_DEAD_COUNT (master_config.h) frames in a row were rejected. */
#define MST_GYRO_BAD_MAX_PERMILLE 100u
#define MST_GYRO_CAL_BAD_MAX 11u
#define MST_GYRO_RATE_WINDOW 100u

/* Slave link. A tick without a fresh status frame from a slave is "held": that slave's two
 * counts are extrapolated with their last per-tick delta and the route goes on (the slave holds
 * its last setpoint itself until its own 30 ms watchdog). The slave is declared lost and the
 * route stopped (both slaves braked) after
 *   MST_SLAVE_TIMEOUT_TICKS (master_config.h: 3) ticks without a status and without any byte from
 *     it: a silent (cut) link stops within 50 ms as before;
 *   MST_SLAVE_LOSSY_TIMEOUT_TICKS ticks without a valid status while bytes still arrive (frames
 *     rejected by the CRC): a lossy link gets 100 ms before the route is stopped. */
#define MST_SLAVE_LOSSY_TIMEOUT_TICKS 10u
/* A route stopped by a lost slave is paused, not abandoned: both slaves stay braked, and when
 * both answer again within MST_SLAVE_RESUME_TICKS (and a START would be accepted) the rest of
 * the route runs on from the current pose; otherwise it is abandoned (a new START is needed).
 * Three setpoint frames lost in a row (a corrupted frame, then a corrupted delimiter that merges
 * the next two) silence a slave for 30 ms and trip its own watchdog: this brakes and resumes. */
#define MST_SLAVE_RESUME_TICKS 50u

/* MASTER_HEALTH (docs/protocol.md) every this many telemetry frames (and after a refused START). */
#define MST_HEALTH_DIV 10u

#endif /* FW_MASTER_FAULTS_H */
