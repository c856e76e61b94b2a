/*
 * mecanav/sil.h - software-in-the-loop runner: plant + the master's position loop + the slaves'
 * RPM loops, each at its own rate, with the UART links between them modelled byte by byte.
 *
 * Time is an integer count of plant ticks (1 / plant_hz); the slaves' RPM loops run every
 * plant_hz / rpm_hz ticks and the master's position loop every plant_hz / position_hz ticks
 * (integer ratios, checked by mns_init). Within a tick where several loops are due the order is:
 * slaves (receive, latch counts, PID, PWM), then the master (gyro, receive, odometry, position
 * controller, send), then the plant step. Details, modes and what is modelled: docs/sil.md.
 *
 * UART: each frame occupies the line for len * 11 bit times at the configured baud (11 bits per
 * byte as simavr counts: start, 8 data, parity slot, stop); frames queue behind each other on one
 * line; a frame is handed to the receiver at the receiver's first tick at or after the frame's
 * last bit, and never in the tick that sent it (at least one tick of latency). Frames are the real
 * bytes of the wire protocol (core/include/mecanav/protocol.h), decoded by the core's streaming
 * decoder at the receiver.
 *
 * Memory: mns_sim_t holds everything (no heap anywhere); the caller allocates it and the log
 * buffer. One log record per position-loop tick.
 */
#ifndef MECANAV_SIL_H
#define MECANAV_SIL_H

#include "mecanav/mn_types.h"
#include "mecanav/kinematics.h"
#include "mecanav/pid.h"
#include "mecanav/pose.h"
#include "mecanav/odometry.h"
#include "mecanav/odom_fused.h"
#include "mecanav/posctl.h"
#include "mecanav/odometry_q.h"
#include "mecanav/posctl_q.h"
#include "mecanav/plant.h"
#include "mecanav/protocol.h"
#include "mecanav/traction.h"

/* Controller modes (docs/sil.md). The non-slip nested and single modes use the odometry's
 * least-squares + gyro heading mode (MN_ODOM_LSQ_GYRO). */
typedef enum mns_mode {
    MNS_MODE_OPEN = 0,              /* the paper's "manual": constant duty from the nominal motor model */
    MNS_MODE_SINGLE = 1,            /* position + RPM control in one loop at position_hz */
    MNS_MODE_NESTED = 2,            /* position loop at position_hz, RPM loops at rpm_hz */
    MNS_MODE_NESTED_SLIP_PAPER = 3, /* nested + MN_ODOM_PAPER_TRIPLET */
    MNS_MODE_NESTED_SLIP = 4,       /* nested + MN_ODOM_SLIP_ID */
    MNS_MODE_NESTED_FUSED = 5,      /* nested, the controller on the fused estimator (odom_fused.h);
                                       float only (fixed_point keeps the twins) */
    MNS_MODE_COUNT = 6
} mns_mode_t;

enum {
    MNS_MAX_WAYPOINTS = 16,     /* = MN_POSCTL_MAX_WAYPOINTS */
    MNS_SLAVE_COUNT = 2,        /* slave 0 drives FL, RL (left side); slave 1 drives FR, RR */
    MNS_FRAME_MAX_BYTES = 64,   /* largest frame on a link, delimiter included */
    MNS_UART_QUEUE = 8,         /* frames waiting or in flight per line */
    MNS_UART_BITS_PER_BYTE = 11
};

/* One direction of one UART line. */
typedef struct mns_uart_frame {
    uint8_t bytes[MNS_FRAME_MAX_BYTES];
    uint16_t len;
    uint64_t sent_tick;   /* tick in which the sender queued it */
    uint64_t arrive_tick; /* tick of its last bit (first tick the receiver may take it) */
} mns_uart_frame_t;

typedef struct mns_uart {
    uint32_t baud;
    uint32_t tick_hz;
    uint64_t line_free_tick; /* the line is busy until this tick (end of the last queued frame) */
    mns_uart_frame_t queue[MNS_UART_QUEUE];
    uint8_t head;
    uint8_t count;
    uint32_t frames_sent;
    uint32_t frames_dropped; /* queue full */
    uint64_t bytes_sent;
} mns_uart_t;

/* Ticks (at tick_hz) that a frame of len bytes occupies the line: ceil(len * 11 * tick_hz / baud). */
uint64_t mns_uart_frame_ticks(uint32_t baud, uint32_t tick_hz, uint16_t len);
/* MN_ERR_RANGE for baud or tick_hz of 0. */
mn_status_t mns_uart_init(mns_uart_t *uart, uint32_t baud, uint32_t tick_hz);
/* Queue a frame at now_tick; it starts when the line is free. MN_ERR_RANGE for len 0 or
 * > MNS_FRAME_MAX_BYTES, MN_ERR_OVERFLOW when the queue is full (counted, frame dropped). */
mn_status_t mns_uart_send(mns_uart_t *uart, uint64_t now_tick, const uint8_t *bytes, uint16_t len);
/* Take the oldest frame whose last bit arrived by now_tick (and not sent in now_tick). Returns
 * true and copies it (len <= cap) when there is one. */
bool mns_uart_receive(mns_uart_t *uart, uint64_t now_tick, uint8_t *bytes, uint16_t cap, uint16_t *len);

/* Gains of every controller the SIL runs (defaults: mns_config_default, from robots/controller.toml
 * through mecanav/tuning.h, the numbers the firmware runs; tuning in docs/sil.md).
 * The position controller's speed limits and tolerances come from the config (route, speeds). */
typedef struct mns_gains {
    mn_pid_config_t rpm_nested;  /* slaves' wheel-speed PID at rpm_hz, output duty -1..1 */
    mn_pid_config_t rpm_single;  /* master's wheel-speed PID at position_hz (single mode) */
    double k_pos_per_s;          /* position controller gains (mn_posctl_config_t), nested/open */
    double k_cross_per_s;
    double k_heading_per_s;
    double single_k_pos_per_s;   /* the same for the single loop */
    double single_k_cross_per_s;
    double single_k_heading_per_s;
    uint8_t single_auto;         /* 1: mns_init sets the single loop's rpm_single.ki and single_k_*
                                    from position_hz by the rule of docs/sil.md; 0: as given */
    double corner_max_rad;
    double wheel_max_radps;      /* the position controller's wheel setpoint limit */
    double open_speed_margin;    /* open loop: duty scale on the nominal motor model (1 = nominal) */
} mns_gains_t;

/* Traction control (core traction.h; docs/control.md "Traction control"): the slaves' slip-limited
 * wheel loops and the master's grip-aware limits. Defaults: robots/controller.toml [traction]
 * through mecanav/tuning.h; the robot's part of the wheel loop comes from cfg.plant. */
typedef struct mns_traction {
    bool enabled;                /* false: the wheel loops and limits as without it */
    double slip_margin;          /* mn_trc_config_t */
    double grip_use;
    double release_per_s;
    double min_torque_duty;
    double backoff;              /* mn_grip_config_t (a_max = the scenario's a_max_mps2) */
    double recover_mps2_per_s;
    double hold_s;
    double a_min_mps2;
} mns_traction_t;

typedef struct mns_config {
    mns_mode_t mode;
    uint32_t position_hz; /* master's loop (the single loop in MNS_MODE_SINGLE) */
    uint32_t rpm_hz;      /* slaves' loops, a multiple of position_hz */
    uint32_t plant_hz;    /* plant step, a multiple of rpm_hz */
    uint32_t uart_baud;
    double duration_s;    /* the run stops here at the latest */
    double settle_s;      /* ... or this long after the controller reports arrival (0 = never early) */
    uint64_t seed;
    double start_pose[3]; /* x_m, y_m, theta_rad */
    uint32_t n_waypoints; /* 1..MNS_MAX_WAYPOINTS */
    double waypoints[MNS_MAX_WAYPOINTS][3];
    double v_max_mps, a_max_mps2, omega_max_radps, alpha_max_radps2;
    double tolerance_m, heading_tolerance_rad;
    double gyro_noise_scale, gyro_bias_scale, spread_scale; /* factors on the plant's values */
    double gyro_cal_s;    /* master's start-up gyro bias calibration at rest before t = 0 (0 = none) */
    mnp_params_t plant;   /* robot (nominal values; the plant draws the unit's spread from seed) */
    mnp_floor_t floor;    /* friction map */
    mns_gains_t gains;
    bool fixed_point;     /* master on the firmware's fixed-point twins mn_odomq / mn_posctlq
                             (odometry every position tick with the latest counts, as the
                             firmware does); false: the float modules [false] */
    mns_traction_t traction;
} mns_config_t;

/* One record per position-loop tick (log.csv row). Wheel order FL, FR, RL, RR. */
typedef struct mns_log_record {
    double t_s;
    double x_m, y_m, theta_rad;                 /* true pose (plant) */
    double x_est_m, y_est_m, theta_est_rad;     /* master's odometry */
    double x_ref_m, y_ref_m, theta_ref_rad;     /* position controller's reference */
    int32_t enc_counts[MN_WHEEL_COUNT];         /* cumulative x4 counts the master used this tick */
    double gyro_rate_radps;                     /* as the odometry used it: the chip's LSB-quantised
                                                   reading minus the start-up bias */
    double gyro_raw_radps;                      /* the chip's reading (rate word / 80 LSB per deg/s) */
    double rpm_set[MN_WHEEL_COUNT];             /* wheel rpm setpoint in force on the slave */
    double rpm_meas[MN_WHEEL_COUNT];            /* wheel rpm the slave measured at its last tick */
    double slip_true_mps[MN_WHEEL_COUNT];       /* contact slip speed from the plant */
    uint8_t slip_flag[MN_WHEEL_COUNT];          /* odometry's slip judgement */
    double current_a[MN_WHEEL_COUNT];           /* motor current (plant) */
    double duty[MN_WHEEL_COUNT];                /* signed duty applied, -1..1 */
    double vx_mps, vy_mps, omega_radps;         /* true twist, field frame */
    uint8_t arrived;                            /* controller's arrival flag */
    /* the fused estimator (runs in every closed-loop mode; the controller uses it in
     * MNS_MODE_NESTED_FUSED) and the inputs it had */
    double gyro_dtheta_rad;                     /* gyro angle over the update, summed at rpm_hz */
    double accel_mps2[2];                       /* mean robot-frame reading over the update, bias
                                                   calibrated (0 without accelerometer) */
    uint8_t accel_valid;
    double fused_pose[3];                       /* x_m, y_m, theta_rad */
    double fused_pose_cov[6];                   /* xx xy xt yy yt tt (m^2, m rad, rad^2) */
    double fused_twist[3];                      /* robot frame vx, vy, omega */
    double fused_twist_cov[6];                  /* the same order (m/s, rad/s squared) */
    uint8_t fused_accel_status;                 /* mn_accel_status_t */
    uint8_t fused_deweight_mask;                /* bit k: wheel k de-weighted */
    uint8_t trc_slip[MN_WHEEL_COUNT];           /* traction control: the wheel loop's MN_TRC_SLIP_* */
    double a_grip_mps2;                         /* traction control: the master's acceleration limit
                                                   (straight ahead; 0 when off) */
    double mu_est;                              /* ... and the mu it implies (0 when off) */
} mns_log_record_t;

/* ---- the simulation ------------------------------------------------------------------------ */

/* One slave board (ATmega32): two motors, their encoders and RPM loops. */
typedef struct mns_slave {
    mn_pid_t pid[2];
    uint8_t wheel[2];               /* mecanav wheel index of motor 0 and 1 */
    uint8_t cmd_mode;               /* MNS_CMD_* of the last setpoint frame */
    double setpoint_radps[2];       /* wheel speed setpoints in force */
    double duty_cmd[2];             /* duties commanded by the master (single/open) */
    int32_t latched[2];             /* counts latched at the last RPM tick */
    int32_t prev[2];
    double meas_radps[2];           /* wheel speed from the last two latches */
    mn_trc_t trc[2];                /* traction control (cfg.traction.enabled) */
    uint8_t trc_events;             /* MN_TRC_SLIP_* of either wheel since the last status */
    double duty[2];                 /* signed duty applied, -1..1 */
    bool reply_due;
    uint8_t seq;
    uint8_t ack_seq;                /* seq of the last setpoint frame applied */
    mn_proto_decoder_t dec;         /* the slave's streaming decoder (core protocol) */
    uint32_t frames_ok, frames_bad;
} mns_slave_t;

/* The master board (ATmega2560): gyro, odometry, position loop (and the single loop's PIDs). */
typedef struct mns_master {
    mn_kinematics_t kin;
    mn_odometry_t odom;
    mn_posctl_t posctl;
    mn_pid_t pid[MN_WHEEL_COUNT];          /* single mode only */
    mn_odom_report_t report;               /* float figures in both arithmetics */
    mn_posctl_output_t out;
    mn_odomq_t odomq;                      /* cfg.fixed_point: the firmware's twins */
    mn_posctlq_t posctlq;
    mn_odomq_report_t reportq;
    mn_posctlq_output_t outq;
    int32_t counts[MN_WHEEL_COUNT];        /* latest counts received from the slaves */
    int32_t prev_counts[MN_WHEEL_COUNT];   /* counts of the previous odometry update */
    double slave_meas_radps[MN_WHEEL_COUNT];
    double slave_duty[MN_WHEEL_COUNT];
    mn_grip_t grip;                        /* traction control: the grip estimate */
    bool slip_reported;                    /* a slave reported MN_FAULT_SLIP since the last tick */
    uint8_t fresh_mask;                    /* bit s: slave s reported since the last update */
    bool have_counts;
    double odom_dt_s;                      /* time since the last odometry update */
    double gyro_radps;                     /* last gyro sample, start-up bias removed */
    double gyro_bias_radps;                /* bias measured at start-up (mean at rest) */
    double setpoint_radps[MN_WHEEL_COUNT]; /* last wheel setpoints sent */
    double duty_cmd[MN_WHEEL_COUNT];       /* last duties sent (single / open) */
    double ref[3];                         /* reference pose for the log */
    uint8_t seq;
    mn_proto_decoder_t dec[MNS_SLAVE_COUNT]; /* one streaming decoder per slave link */
    uint32_t frames_ok, frames_bad;
    /* open loop ("manual"): one constant drive per route segment */
    uint32_t open_segment;
    double open_segment_end_s[MNS_MAX_WAYPOINTS];
    double open_duty[MNS_MAX_WAYPOINTS][MN_WHEEL_COUNT];
    /* fused estimator: gyro and accelerometer sampled at rpm_hz between position updates */
    mn_fused_t fused;
    mn_fused_report_t freport;
    bool fused_ok;                         /* initialised */
    double gyro_acc_rad, accel_acc[2];     /* sums since the last update (rate x dt) */
    double acc_s;                          /* time summed */
    double accel_bias_mps2[2];             /* measured at start-up at rest */
    double last_dtheta_rad, last_accel[2]; /* the inputs of the last update, for the log */
    bool last_accel_valid;
    /* external chassis command (mns_set_chassis_command), replaces the position controller */
    bool external;
    mn_chassis_speeds_t external_cmd;
} mns_master_t;

typedef struct mns_sim {
    mns_config_t cfg;
    mnp_plant_t plant;
    mnp_inputs_t inputs;
    mns_uart_t down[MNS_SLAVE_COUNT];  /* master -> slave s */
    mns_uart_t up[MNS_SLAVE_COUNT];    /* slave s -> master */
    mns_slave_t slave[MNS_SLAVE_COUNT];
    mns_master_t master;
    uint64_t tick;                     /* plant ticks since start */
    uint32_t ticks_per_rpm;            /* plant ticks per RPM tick */
    uint32_t rpm_per_pos;              /* RPM ticks per position tick */
    uint64_t pos_ticks;                /* position ticks done */
    double t_s;                        /* simulated time */
    double arrived_since_s;            /* time of arrival, < 0 while not arrived */
    double open_end_s;                 /* open loop: time the drive stops */
    bool finished;
    uint32_t records;
} mns_sim_t;

/* Command kinds of a setpoint frame. */
typedef enum mns_cmd_mode {
    MNS_CMD_SPEED = 0, /* wheel speed setpoints for the slave's RPM loop */
    MNS_CMD_DUTY = 1,  /* duties applied as they are (single loop, open loop) */
    MNS_CMD_BRAKE = 2  /* brake both motors */
} mns_cmd_mode_t;

/* Defaults: reference robot, uniform mu 0.7 floor, nested mode, the firmware's rates, link baud,
 * tolerances, gyro calibration and gains (mecanav/tuning.h: 100 Hz / 1 kHz, 250000 baud), plant at
 * 10 kHz, a 1 m goal straight ahead. The PIDs' feedforward kff is kff_free_speed_share / free wheel
 * speed of the reference motor and gear: recompute it after changing cfg->plant's motor or gear
 * (mecanav.sil does). */
mn_status_t mns_config_default(mns_config_t *cfg);

/* Set the single loop's gains (rpm_single.ki, single_k_*) for a loop at position_hz by the rule
 * of docs/sil.md (what mns_init applies when gains.single_auto is 1). MN_ERR_RANGE for 0 Hz. */
mn_status_t mns_single_gains_for_rate(mns_gains_t *gains, uint32_t position_hz);

/* Validate cfg and set the simulation at t = 0 (plant at rest at the start pose, controllers
 * reset, path set). MN_ERR_NULL, MN_ERR_NONFINITE, MN_ERR_RANGE (rates not integer ratios,
 * no waypoints, ...), or the status of the core/plant init that refused a value; *sim is then
 * not usable (mns_finished() is true). */
mn_status_t mns_init(mns_sim_t *sim, const mns_config_t *cfg);

/* Number of records a whole run can write: floor(duration_s * position_hz) + 1. */
uint32_t mns_max_records(const mns_config_t *cfg);

/* Advance one position-loop tick and write its record (rec may be NULL). MN_ERR_STATE once
 * finished. */
mn_status_t mns_step(mns_sim_t *sim, mns_log_record_t *rec);

/* Run up to capacity ticks (or until finished), records into buf[0..*n_written). */
mn_status_t mns_run(mns_sim_t *sim, mns_log_record_t *buf, uint32_t capacity, uint32_t *n_written);

/* True when the run has reached duration_s, or settle_s after arrival, or failed to init. */
bool mns_finished(const mns_sim_t *sim);

/* Replace the position controller by an external robot-frame chassis command (cmd != NULL) from
 * the next tick on, or give control back to it (cmd == NULL). For harnesses that drive the same
 * plant and RPM loops with another path follower. Closed-loop modes only (MN_ERR_STATE in open). */
mn_status_t mns_set_chassis_command(mns_sim_t *sim, const mn_chassis_speeds_t *cmd);

#endif /* MECANAV_SIL_H */
