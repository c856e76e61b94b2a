/*
 * firmware/master/diag.h - the master's diagnostic counters, one global struct `fw_diag` at a
 * fixed symbol so that a debugger or the simavr harnesses (tests/firmware, pil/) can read it by
 * name (avr-nm) without a protocol message. Only uint16_t fields: the layout is the same on the
 * AVR and on a PC (offsetof works on both sides).
 */
#ifndef FW_MASTER_DIAG_H
#define FW_MASTER_DIAG_H

#include <stdint.h>

typedef struct fw_diag {
    uint16_t loops;             /* position-loop iterations since boot (wraps) */
    uint16_t overruns;          /* iterations that ended after the next tick was due */
    uint16_t loop_ticks_max;    /* longest iteration, Timer1 counts of 4 us */
    uint16_t loop_ticks_last;   /* last iteration, Timer1 counts of 4 us */
    uint16_t gyro_ok;           /* gyro frames accepted */
    uint16_t gyro_rejects;      /* gyro frames rejected (parity + status + fault) */
    uint16_t gyro_parity;       /* of which: parity */
    uint16_t gyro_bad_run;      /* rejected in a row (>= MST_GYRO_DEAD_COUNT: gyro dead) */
    uint16_t slave_status[2];   /* status frames accepted per slave */
    uint16_t slave_rejects[2];  /* frames rejected per slave link (protocol + UART errors) */
    uint16_t slave_timeouts[2]; /* times a slave was declared lost */
    uint16_t host_cmds;         /* host commands accepted */
    uint16_t host_rejects;      /* host frames rejected */
    uint16_t idle_spins_full;   /* spins of hal_tick_wait() in a whole idle tick (boot calibration) */
    uint16_t load_permille;     /* CPU load over the last second, 0.1 %: 1 - spins / idle_spins_full */
    uint16_t gyro_cal_restarts; /* start-up gyro calibration restarted (robot moved, gyro or slave fault) */
    uint16_t gyro_cal_samples;  /* samples averaged by the calibration that completed (0: not done) */
    uint16_t gyro_bias;         /* bias measured at start-up: int16 two's complement, 1e-5 rad/s */
    uint16_t tx_drops;          /* setpoint frames not queued: a slave UART's transmit ring full */
    /* faults (master_faults.h) */
    uint16_t gyro_missing;      /* ticks without a gyro answer (SPI still busy): dropped like a rejected frame */
    uint16_t gyro_bad_permille; /* rejected or missing share of the last MST_GYRO_RATE_WINDOW frames */
    uint16_t gyro_cal_dropped;  /* frames dropped by the calibration that completed */
    uint16_t start_refusals;    /* START commands refused (reason: MASTER_HEALTH last_refusal) */
    uint16_t last_refusal;      /* mn_start_block_t of the last refused START */
    uint16_t slave_held[2];     /* ticks a slave's status was missing and its counts extrapolated */
    uint16_t slave_held_max[2]; /* longest run of such ticks */
    uint16_t route_pauses;      /* routes braked because a slave was lost */
    uint16_t route_resumes;     /* of which resumed: the slave answered again in time */
    uint16_t frozen_ticks;      /* updates with an encoder flagged frozen by the odometry */
    uint16_t frozen_mask;       /* wheels ever flagged frozen (bit k: wheel k) */
} fw_diag_t;

#endif /* FW_MASTER_DIAG_H */
