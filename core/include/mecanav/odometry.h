/*
 * mecanav/odometry.h - dead reckoning of a four-wheel holonomic drive from encoder counts and a
 * yaw-rate gyro, with slip handling selectable at run time.
 *
 * Each update takes the CUMULATIVE encoder counts of the four wheels (int32, wrap-around safe:
 * deltas are taken modulo 2^32), the gyro rate and, optionally, the RPM loops' setpoints and
 * motor commands; it returns a report with the kinematic residual, the per-triplet gyro
 * mismatches and the wheel(s) judged slipping. Integration is exact for a constant twist over
 * the step (twist exponential, as WPILib): the robot moves on a circular arc, not a chord.
 * Derivation: docs/derivations/odometry.md; slip identifier: docs/derivations/slip.md.
 *
 * Modes (mn_odom_mode_t):
 *   MN_ODOM_WHEELS         least-squares forward kinematics, heading from the wheels.
 *   MN_ODOM_LSQ_GYRO       least-squares translation, heading from the gyro (what WPILib does).
 *   MN_ODOM_PAPER_TRIPLET  the paper's rule (section III.A): of the four 3-wheel triplets use the one
 *                          whose rotation is closest to the gyro's (its closest-triplet rule also
 *                          covers several slipping wheels); ties go to the lower paper equation
 *                          number (9)..(12). Heading from the gyro.
 *   MN_ODOM_SLIP_ID        mecanav's identifier (slip_id.h) names the slipping wheel of each
 *                          diagonal pair; translation from the other wheels and the gyro's
 *                          rotation (one slip: the triplet without the named wheel); heading from
 *                          the gyro.
 * Without a valid gyro reading every mode falls back to MN_ODOM_WHEELS for that update (the
 * report says so).
 *
 * The paper's wheels V1..V4 and mecanav's order FL, FR, RL, RR: see mn_paper_wheel_map below.
 */
#ifndef MECANAV_ODOMETRY_H
#define MECANAV_ODOMETRY_H

#include "mecanav/mn_types.h"
#include "mecanav/kinematics.h"
#include "mecanav/pose.h"
#include "mecanav/slip_id.h"

typedef enum mn_odom_mode {
    MN_ODOM_WHEELS = 0,
    MN_ODOM_LSQ_GYRO = 1,
    MN_ODOM_PAPER_TRIPLET = 2,
    MN_ODOM_SLIP_ID = 3,
    MN_ODOM_MODE_COUNT = 4
} mn_odom_mode_t;

/*
 * The paper's wheel numbering. Its equations (2)-(5) at theta = 0 read
 *   V1 = (-vx + vy)/sqrt2 + R w   V2 = (-vx - vy)/sqrt2 + R w
 *   V3 = ( vx - vy)/sqrt2 + R w   V4 = ( vx + vy)/sqrt2 + R w
 * and with V = r w_wheel / sqrt2 (the hub speed along the roller axis) they match mecanav's wheel
 * equations as
 *   V1 = -r w_FL/sqrt2, V2 = -r w_RL/sqrt2, V3 = +r w_RR/sqrt2, V4 = +r w_FR/sqrt2
 * (the paper counts the left wheels' positive sense the other way; V1..V4 go counter-clockwise
 * round the robot). THE table, used by every module and test (docs/derivations/kinematics.md):
 * mn_paper_wheel_map[n-1] = { mecanav wheel index, sign } for the paper's Vn.
 * The paper's triplet (9)..(12) excludes V1..V4 in that order.
 */
typedef struct mn_paper_wheel {
    uint8_t wheel; /* mn_wheel_index_t */
    int8_t sign;   /* V_n = sign * r * w_wheel / sqrt(2) */
} mn_paper_wheel_t;

extern const mn_paper_wheel_t mn_paper_wheel_map[MN_WHEEL_COUNT];

/* Encoder and gear train, the same for the four wheels. */
typedef struct mn_encoder_config {
    int32_t counts_per_turn; /* lines per channel per motor-shaft turn, > 0 (512 on the paper's RE 40) */
    uint8_t decoding;        /* edges counted per line: 1, 2 or 4 (x1/x2/x4 quadrature decoding) */
    mn_real_t gear_ratio;    /* motor turns per wheel turn, > 0 (15 for the reference gearhead) */
} mn_encoder_config_t;

/*
 * Frozen-encoder detection (every mode). Wheel k is flagged frozen when its count has not changed
 * for `updates` updates in a row while in each of them the other three wheels said it turned and
 * its motor was driven: the residual row's signed sum of the deltas (with d_k = 0 it is, up to
 * sign, the count delta the other three imply for wheel k: n . w = 0 on a consistent robot) is at
 * least min_counts, and |motor command| >= min_duty when the commands are valid. A flagged wheel
 * is left out of the odometry: translation from the triplet without it, heading from the gyro
 * (MN_ODOM_WHEELS or no valid gyro: from that triplet's rotation); the report's slip_mask and
 * frozen_mask have it. Its flag clears at its first count change. Two flagged wheels: the one
 * frozen longer is left out (both reported). Needs a residual row whose entries have one
 * magnitude (every mecanum X layout: otherwise never flagged); updates = 0 turns it off. A wheel
 * that does not turn while the others do is flagged too (blocked, or sliding with its rollers
 * locked): either way its count is not the robot's motion.
 * Detection time: `updates` x the update interval from the first update the wheel's count should
 * have changed (defaults: 10 updates, 0.1 s at the firmware's 10 ms).
 */
typedef struct mn_frozen_config {
    uint8_t updates;    /* updates in a row, 0 = off (default 10) */
    uint8_t min_counts; /* |residual counts| per update, >= 1 (default 4) */
    mn_real_t min_duty; /* |motor command|, 0..1 (default 0.10) */
} mn_frozen_config_t;

typedef struct mn_odom_config {
    uint8_t mode;              /* mn_odom_mode_t */
    mn_encoder_config_t encoder;
    mn_slip_config_t slip;     /* identifier tuning; thresholds also used for the report */
    mn_frozen_config_t frozen; /* frozen-encoder detection (above) */
} mn_odom_config_t;

/* Input of one update. */
typedef struct mn_odom_input {
    int32_t counts[MN_WHEEL_COUNT];           /* cumulative counts, FL, FR, RL, RR */
    mn_real_t gyro_rate_radps;                /* yaw rate, counter-clockwise positive */
    bool gyro_valid;
    mn_real_t setpoint_radps[MN_WHEEL_COUNT]; /* wheel speed setpoints of the RPM loops (optional) */
    bool setpoint_valid;
    mn_real_t motor_cmd[MN_WHEEL_COUNT];      /* motor command, duty -1..1 (optional) */
    bool motor_cmd_valid;
} mn_odom_input_t;

/* Report of one update. */
typedef struct mn_odom_report {
    mn_real_t wheel_radps[MN_WHEEL_COUNT];         /* measured wheel speeds from the count deltas */
    mn_real_t residual_radps;                      /* kinematic consistency residual n . w */
    mn_real_t triplet_omega_radps[MN_WHEEL_COUNT]; /* rotation from the triplet without wheel k */
    mn_real_t gyro_mismatch_radps[MN_WHEEL_COUNT]; /* triplet_omega - gyro (0 without gyro) */
    uint8_t slip_mask;                             /* bit k: wheel k judged slipping */
    int8_t slip_wheel;                             /* wheel named slipping 0..3, or -1 */
    int8_t triplet_used;                           /* wheel excluded from the translation, -1 = all four
                                                      (slip-id with two named wheels: the one with the
                                                      larger slip; slip_mask has both) */
    uint8_t evidence;                              /* mn_slip_evidence_t (MN_ODOM_SLIP_ID mode) */
    uint8_t mode_used;                             /* mode actually applied (fallback without gyro) */
    bool gyro_used;                                /* heading came from the gyro */
    uint8_t frozen_mask;                           /* bit k: wheel k's encoder flagged frozen (left out) */
    mn_chassis_speeds_t chassis;                   /* robot-frame speeds integrated this update */
} mn_odom_report_t;

/* One row of a kinematic matrix prepared for count deltas: when its non-zero entries have one
 * magnitude (every row of the mecanum X layout), row . w = mag * sum(sign_i * delta_i) * scale
 * in integer adds plus one conversion (AVR: no soft-float multiply per wheel). */
typedef struct mn_odom_row {
    int8_t sign[MN_WHEEL_COUNT];
    uint8_t pos_mask, neg_mask; /* bit i: sign[i] > 0, sign[i] < 0 */
    mn_real_t mag;
    mn_real_t scale;  /* mag * wheel rad/s per count at the cached dt (see mn_odometry_t) */
    bool uniform;
} mn_odom_row_t;

/* Odometry state. Holds a pointer to the kinematics: it must outlive the odometry. */
typedef struct mn_odometry {
    const mn_kinematics_t *kin;
    mn_odom_config_t cfg;
    mn_real_t rad_per_count;                  /* 2 pi / (counts_per_turn * decoding * gear_ratio) */
    mn_slip_id_t slip;
    int32_t last_counts[MN_WHEEL_COUNT];
    mn_pose2d_t pose;
    mn_real_t heading_cs[2];                  /* cos, sin of pose.theta_rad, carried (no trig per update) */
    mn_odom_row_t row_residual;               /* kin->null_vec */
    mn_odom_row_t row_fwd[3];                 /* kin->fwd */
    mn_odom_row_t row_tri[MN_WHEEL_COUNT][3]; /* kin->triplet */
    uint8_t tri_omega_alias[MN_WHEEL_COUNT];  /* triplet k's rotation row equals triplet alias[k]'s */
    mn_real_t theta_comp;                     /* compensation of the heading's running sum */
    mn_real_t k_dt_s;                         /* dt of the cached conversion (0: none yet) */
    mn_real_t k_radps_per_count;              /* rad_per_count / k_dt_s; the rows' scale uses it */
    uint8_t renorm_count;
    uint8_t frozen_run[MN_WHEEL_COUNT];       /* updates in a row wheel k looked frozen (saturating) */
    uint8_t frozen_mask;                      /* wheels flagged frozen */
    int16_t frozen_min_q15;                   /* cfg.frozen.min_duty in Q15 (the twin's commands) */
    bool initialised;
} mn_odometry_t;

/* Defaults: paper's encoder (512 lines, x4, 15:1), mode MN_ODOM_SLIP_ID, mn_slip_config_default(),
 * frozen-encoder detection on (10 updates, 4 counts, 10 % duty). */
mn_status_t mn_odom_config_default(mn_odom_config_t *cfg);

/* Bind to kin, validate cfg, and reset from the current counts to the given pose. */
mn_status_t mn_odom_init(mn_odometry_t *odom, const mn_kinematics_t *kin, const mn_odom_config_t *cfg,
                         const int32_t counts[MN_WHEEL_COUNT], const mn_pose2d_t *pose);

/* Reset from the current readings: the next delta is taken from these counts; pose set. */
mn_status_t mn_odom_reset(mn_odometry_t *odom, const int32_t counts[MN_WHEEL_COUNT], const mn_pose2d_t *pose);

/* Select the mode at run time (MN_ERR_RANGE for an unknown mode). The identifier's history is reset. */
mn_status_t mn_odom_set_mode(mn_odometry_t *odom, mn_odom_mode_t mode);

/* One update over dt_s (> 0). report may be NULL. Bad input leaves the state (and report) unchanged. */
mn_status_t mn_odom_update(mn_odometry_t *odom, const mn_odom_input_t *in, mn_real_t dt_s,
                           mn_odom_report_t *report);

/* Current pose estimate (field frame). */
mn_status_t mn_odom_get_pose(const mn_odometry_t *odom, mn_pose2d_t *pose);

/* Wheel angle of one count delta: 2 pi / (counts_per_turn * decoding * gear_ratio), rad. */
mn_status_t mn_odom_rad_per_count(const mn_encoder_config_t *enc, mn_real_t *rad_per_count);

/* Exact-arc pose update for a constant robot-frame twist over dt_s (the integrator of
 * mn_odom_update, exposed for tests and the plant-free tools). pose is updated in place. */
mn_status_t mn_odom_integrate_twist(mn_pose2d_t *pose, const mn_chassis_speeds_t *twist, mn_real_t dt_s);

#endif /* MECANAV_ODOMETRY_H */
