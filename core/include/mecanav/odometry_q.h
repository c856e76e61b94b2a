/*
 * mecanav/odometry_q.h - fixed-point twin of mecanav/odometry.h for the 8-bit master (ATmega2560).
 *
 * Twin contract
 *   Same law as   mecanav/odometry.h: the same four modes with the same meanings, the same report
 *                 fields and verdicts. Per update the common path is integer only: count deltas,
 *                 the residual and the triplet rotations as signed sums of the deltas, the gyro
 *                 mismatches, the paper's closest triplet (integer mismatches compared exactly;
 *                 ties: the lower paper equation), the slip identifier's quiet test, translation,
 *                 heading and the exact-arc step. On a slip tick of MN_ODOM_SLIP_ID the pairwise
 *                 decision of slip_id.c runs on the integer figures (odometry_q.c slip_tick_q);
 *                 where a cue needs it (load transfer, a scale that does not fit) the float
 *                 identifier (slip_id.c, one implementation) runs on float figures made from the
 *                 integer sums.
 *   Differs in    formats: the pose in those of mecanav/fixed.h (x, y in 2^-16 m, heading as a
 *                 binary angle, cos/sin Q14 carried from update to update), every row a scale
 *                 hi + lo / 2^16 fixed at init for the one dt;
 *                 saturation: a slip tick's translation to 0.2 m per update, its correction to
 *                 +-32767 2^-16 m; what does not fit the formats is refused (MN_ERR_RANGE, below);
 *                 rounding: every integrated sum (heading, displacement, position) floors with its
 *                 remainder carried, so nothing drifts; the arc's rotation is rounded to Q14, a
 *                 slip tick's correction to 2^-16 m without a remainder.
 *   Error bound   against mn_odom_update on the same inputs (double build), per coordinate
 *                 |x - x_float| <= U sum(|dx| + |dy|) + 2^-17 m per slip-tick correction
 *                 + 4 2^-16 m, U = 2.25 2^-14 (dx, dy the float module's steps); heading within
 *                 (2 + sum(units) / 2^17) bam (units: the gyro's 2^-16 rad/s each update, or the
 *                 omega row's count sums); gyro mismatches within (2 + (|gyro| + 4 8191) / 2^17)
 *                 bam; verdicts equal except where a compared figure lies within a quantum
 *                 (4 bam of mismatch) of its threshold. In the float build (mn_real_t float, the
 *                 AVR's) the float module's own rounding adds 2^-23 (|x| + |y| + |step|) + 2^-22
 *                 |step| per update.
 *                 Derivation: docs/derivations/odometry_q.md.
 *   Tested by     tests/c/core/test_odometry_q.c: that bound at every update of a drive with slips
 *                 on single wheels and pairs, gyro dropouts and noise from a seed, in every mode
 *                 (tests/c/core/diff_harness.h, shared by the twins' differential tests); the
 *                 closed-form arc, a pure spin, the heading wrap, one hour of gyro integration.
 *                 tests/c/core/test_odometry_q_float.c: the float build against the float module.
 *
 * dt is fixed at init (the firmware's tick): every scale is an integer computed there. The state
 * embeds a float mn_odometry_t initialised by mn_odom_init (configuration validation, the rows,
 * the identifier's state and history); its pose is not used.
 *
 * What the twin cannot do exactly makes mn_odomq_init return MN_ERR_RANGE (use mn_odom_* then):
 *   - a layout whose rows are not "uniform" (every non-zero entry of one magnitude: true for every
 *     mecanum X layout), or without the identifier's pairwise quiet test (pairwise, pair_ls, both
 *     pair triplets: the mecanum X layout has them);
 *   - scales that do not fit the twin's integer formats: 32768 bam (4.8e-5 rad) of rotation or
 *     32768 2^-24 m (2 mm) of translation per count-sum or more (the rotation rows need about
 *     10,600 counts per wheel turn on the reference geometry; it has 30,720), or a per-update
 *     count limit (below) under 64;
 *   - dt_s not finite or outside (0, 3] s.
 * Per update, MN_ERR_RANGE (state untouched) for:
 *   - |count delta| > max_delta_counts (<= 8191 counts per update, smaller when a displacement or
 *     a wheel-heading step of 0.5 rad would not fit; 8191 for the reference robot at 10 ms, i.e.
 *     12.8 m/s of wheel surface speed);
 *   - |gyro rate| * dt > 0.5 rad (50 rad/s at 10 ms);
 *   - a pose leaving +-32767 m.
 *
 * Units of the integer report (mn_odomq_report_t); mn_odomq_report_to_float gives the float
 * report of mn_odom_update:
 *   delta_counts        count delta of each wheel this update (wheel rad/s = delta * rad_per_count / dt)
 *   residual_counts     signed sum of the deltas over the residual row's non-zero entries
 *                       (residual rad/s = residual_counts * |n_i| * rad_per_count / dt)
 *   triplet_dtheta_bam  rotation over the update from triplet k, binary angle (2^32 per turn)
 *   gyro_mismatch_bam   triplet_dtheta - gyro rotation over the update (0 without the gyro)
 *   dx_q16m, dy_q16m    robot-frame displacement integrated this update, 2^-16 m
 *   dtheta_bam          heading change integrated this update
 * The flags (slip_mask, slip_wheel, triplet_used, evidence, mode_used, gyro_used) are those of
 * mn_odom_report_t.
 */
#ifndef MECANAV_ODOMETRY_Q_H
#define MECANAV_ODOMETRY_Q_H

#include "mecanav/mn_types.h"
#include "mecanav/fixed.h"
#include "mecanav/odometry.h"

/* Largest count delta per update the formats allow (before the per-configuration limit). */
#define MN_ODOMQ_MAX_DELTA_COUNTS 8191

/* Input of one update. */
typedef struct mn_odomq_input {
    int32_t counts[MN_WHEEL_COUNT];           /* cumulative counts FL, FR, RL, RR (wrap-around safe) */
    int32_t gyro_q16radps;                    /* yaw rate, 2^-16 rad/s, counter-clockwise positive */
    bool gyro_valid;
    int32_t setpoint_q16radps[MN_WHEEL_COUNT]; /* wheel speed setpoints, 2^-16 rad/s (any int32;
                                                * read on slip ticks, as mn_odom_input_t's) */
    bool setpoint_valid;
    int16_t motor_cmd_q15[MN_WHEEL_COUNT];    /* motor duties in Q15 (32767 = +1; mn_q_duty_q15 of
                                               * mn_odom_input_t's -1..1), any int16 */
    bool motor_cmd_valid;
} mn_odomq_input_t;

/* Report of one update (units in the header comment). */
typedef struct mn_odomq_report {
    int16_t delta_counts[MN_WHEEL_COUNT];
    int16_t residual_counts;
    int32_t triplet_dtheta_bam[MN_WHEEL_COUNT];
    int32_t gyro_mismatch_bam[MN_WHEEL_COUNT];
    int16_t dx_q16m;
    int16_t dy_q16m;
    int32_t dtheta_bam;
    uint8_t slip_mask;
    int8_t slip_wheel;
    int8_t triplet_used;
    uint8_t evidence;
    uint8_t mode_used;
    bool gyro_used;
} mn_odomq_report_t;

/* A non-negative scale hi + lo / 2^16 (integer part < 2^15) applied to a signed integer. */
typedef struct mn_odomq_scale {
    int16_t hi;
    uint16_t lo;
} mn_odomq_scale_t;

/* Rows of the update as sign masks (bit i: +d_i, -d_i) of the signed count sums. */
enum {
    MN_ODOMQ_ROW_RESIDUAL = 0,
    MN_ODOMQ_ROW_VX = 1,
    MN_ODOMQ_ROW_VY = 2,
    MN_ODOMQ_ROW_OMEGA = 3,
    MN_ODOMQ_ROW_TRI = 4,   /* 4 + 3 k + r: triplet k (without wheel k), row r = vx, vy, omega */
    MN_ODOMQ_ROW_COUNT = 16
};

/* Twin state (the fields the update reads first: short offsets on the AVR). Holds a pointer to
 * the kinematics (through f): it must outlive the odometry. */
typedef struct mn_odomq {
    int32_t last_counts[MN_WHEEL_COUNT];      /* counts of the previous update */
    mn_qpose_t pose;
    uint16_t theta_rem;                       /* heading remainder, 2^-16 bam */
    uint16_t x_frac, y_frac;                  /* position remainders, 2^-30 m (0..16383) */
    uint16_t dx_rem, dy_rem;                  /* robot-frame displacement remainders, 2^-40 m */
    uint8_t dx_rem8, dy_rem8;                 /* and 2^-24 m */
    uint8_t mode;                             /* mn_odom_mode_t (copy of f.cfg.mode) */
    uint8_t tri_count;                        /* distinct triplet rotation rows */
    uint8_t tri_of[MN_WHEEL_COUNT];           /* triplet k's rotation row: tri_row[tri_of[k]], 0xFF: none */
    uint8_t tri_row_pm[MN_WHEEL_COUNT], tri_row_nm[MN_WHEEL_COUNT];
    mn_odomq_scale_t k_tri_row[MN_WHEEL_COUNT]; /* bam per count-sum */
    uint8_t pair_tri[2];                      /* triplet whose mismatch gives pair p's discrepancy */
    int32_t pair_limit_bam[2];                /* |that mismatch| > this: pair p slips */
    int16_t residual_limit_counts;            /* |residual_counts| > this: residual over threshold */
    int16_t max_delta_counts;                 /* |count delta| limit per update */
    int32_t max_gyro_q16radps;                /* |gyro| limit: 0.5 rad per update */
    mn_odomq_scale_t k_gyro;                  /* bam per update per 2^-16 rad/s */
    mn_odomq_scale_t k_fwd[2];                /* least-squares vx, vy rows: 2^-24 m per count-sum */
    mn_odomq_scale_t k_omega;                 /* least-squares omega row: bam per count-sum */
    mn_odomq_scale_t k_tri[MN_WHEEL_COUNT][2];/* triplet vx, vy rows: 2^-24 m per count-sum */
    uint8_t row_pm[MN_ODOMQ_ROW_COUNT], row_nm[MN_ODOMQ_ROW_COUNT];
    mn_real_t dt_s;
    mn_real_t radps_per_count;                /* rad_per_count / dt */
    mn_real_t residual_radps_per_count;       /* |n_i| rad_per_count / dt */
    mn_real_t radps_per_bam;                  /* 2 pi / 2^32 / dt */
    mn_real_t q16m_per_mps;                   /* dt 2^16 */
    /* Slip ticks: the pairwise decision of slip_id.c (update_pairwise, decide_pair) on the integer
     * figures (odometry_q.c slip_tick_q); the float identifier only where a cue needs it. */
    bool slipq;                               /* usable (load-transfer cue off, scales fit) */
    int8_t pair_sd[2];                        /* sign of pair_c[p]: sign(d_p) = pair_sd sign(mismatch) */
    int8_t pair_si[2];                        /* sign of pair_inv_lambda[p] */
    mn_odomq_scale_t torque_kq;               /* w / w_free in Q15 per count: floor(counts torque_kq) */
    int16_t deadband_q15;                     /* torque deadband, Q15 of duty */
    mn_real_t pair_kd[2];                     /* d_p in rad/s of wheel per bam of mismatch (pair_c / (bam/rad dt)) */
    mn_odomq_scale_t pair_kc[2][2];           /* |least-squares correction| per bam of mismatch, 2^-32 m (< 4) */
    int8_t pair_kc_sgn[2][2];                 /* and its sign */
    /* Both pairs name a wheel: pair 1's slip beats pair 0's iff |m1| > |m0| R[a][b], a (b) = 0 when
     * pair 0 (1) named its wheel i, 1 for wheel j; R the ratio of the two |slip| per bam. */
    mn_odomq_scale_t slip_ratio[2][2];
    bool slip_ratio_q;                        /* every ratio below 3.9 (else the float comparison) */
    bool initialised;
    mn_odometry_t f;                          /* float module: config, rows, identifier state */
} mn_odomq_t;

/* Bind to kin, validate cfg (mn_odom_init) and this twin's limits (above), reset to pose from the
 * counts. dt_s is the update interval of every later update. On error q is untouched. */
mn_status_t mn_odomq_init(mn_odomq_t *q, const mn_kinematics_t *kin, const mn_odom_config_t *cfg,
                          const int32_t counts[MN_WHEEL_COUNT], const mn_pose2d_t *pose, mn_real_t dt_s);

/* Reset from the current counts to pose (remainders cleared, identifier history forgotten). */
mn_status_t mn_odomq_reset(mn_odomq_t *q, const int32_t counts[MN_WHEEL_COUNT], const mn_pose2d_t *pose);

/* Select the mode at run time (MN_ERR_RANGE for an unknown mode); the identifier's history is reset. */
mn_status_t mn_odomq_set_mode(mn_odomq_t *q, mn_odom_mode_t mode);

/* One update over the init's dt. rep may be NULL. Bad input leaves the state (and rep) unchanged. */
mn_status_t mn_odomq_update(mn_odomq_t *q, const mn_odomq_input_t *in, mn_odomq_report_t *rep);

/* Current pose as floats (theta in [-pi, pi)). */
mn_status_t mn_odomq_get_pose(const mn_odomq_t *q, mn_pose2d_t *pose);

/* Current pose in the fixed-point formats, with the heading's cos/sin (mn_q_sincos). */
mn_status_t mn_odomq_get_qpose(const mn_odomq_t *q, mn_qpose_t *qpose);

/* The integer report as mn_odom_update's float report (telemetry, tests). */
mn_status_t mn_odomq_report_to_float(const mn_odomq_t *q, const mn_odomq_report_t *rep, mn_odom_report_t *out);

#endif /* MECANAV_ODOMETRY_Q_H */
