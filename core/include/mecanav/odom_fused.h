/*
 * mecanav/odom_fused.h - the fused odometry estimator (MN_ODOM_FUSED): an extended Kalman filter
 * over the pose, the robot-frame chassis velocity, the accelerometer's and the gyro's biases and
 * each wheel's radius error, with its covariance.
 *
 * What it fuses, per position-loop update (derivation: docs/derivations/fused.md):
 *   - the gyro, integrated at its own sample rate between updates (gyro_dtheta_rad: the caller
 *     sums rate x sample interval at >= 1 kHz); without it, rate x dt of the update;
 *   - the planar accelerometer (optional): propagates the velocity between updates, so the wheels
 *     become measurements that can be tested one by one against a prediction that does not come
 *     from them. A wheel whose speed disagrees with the prediction by more than the gate is
 *     de-weighted (its measurement variance grows with its disagreement), so two, three or all
 *     four slipping wheels leave the velocity to the accelerometer;
 *   - the encoder counts, the motor commands and the setpoints through the slip identifier
 *     (slip_id.h, run by an inner mn_odometry_t in MN_ODOM_SLIP_ID mode): the wheel it names from
 *     the torque direction of the motor model is de-weighted too (without an accelerometer this is
 *     the only cue, and the estimate equals slip-id's translation up to the de-weighting);
 *   - the frozen-encoder detection of the inner odometry (a frozen wheel is de-weighted).
 * Accelerometer faults (not finite, saturated, stuck, physically implausible, or absent) are
 * flagged in the report; the update then runs without it (velocity as a random walk), which
 * changes no state abruptly: the pose never jumps.
 *
 * State (MN_FUSED_N = 12): x, y, theta (field frame), vx, vy (robot frame, mean over the last
 * update), bias of the accelerometer x, y (robot frame), gyro bias, relative radius error of the
 * four wheels. The covariance P is full (12 x 12). No heap, no OS; time only as dt.
 */
#ifndef MECANAV_ODOM_FUSED_H
#define MECANAV_ODOM_FUSED_H

#include "mecanav/mn_types.h"
#include "mecanav/kinematics.h"
#include "mecanav/odometry.h"
#include "mecanav/pose.h"

enum {
    MN_FUSED_N = 12,
    MN_FUSED_X = 0, MN_FUSED_Y = 1, MN_FUSED_TH = 2, MN_FUSED_VX = 3, MN_FUSED_VY = 4,
    MN_FUSED_BAX = 5, MN_FUSED_BAY = 6, MN_FUSED_BG = 7, MN_FUSED_E0 = 8
};

/* What the filter made of the accelerometer reading of one update. */
typedef enum mn_accel_status {
    MN_ACCEL_OK = 0,          /* used */
    MN_ACCEL_ABSENT = 1,      /* no reading this update (none fitted, or a dropped sample) */
    MN_ACCEL_NONFINITE = 2,   /* NaN or infinite */
    MN_ACCEL_SATURATED = 3,   /* |x| or |y| at or above 98 % of the range */
    MN_ACCEL_STUCK = 4,       /* the same reading, bit for bit, accel_stuck_updates times in a row */
    MN_ACCEL_IMPLAUSIBLE = 5  /* |a| above accel_plausible_mps2 (no floor transmits that) */
} mn_accel_status_t;

typedef struct mn_fused_config {
    mn_odom_config_t odom;             /* encoder, identifier, frozen detection (mode is forced to
                                          MN_ODOM_SLIP_ID for the inner odometry) */
    mn_real_t enc_sigma_radps;         /* wheel-speed noise beyond quantisation (rollers, contact),
                                          1 sigma per update; > 0 (default 0.1) */
    mn_real_t slip_sigma_radps;        /* least std of a wheel judged slipping; > 0 (default 3) */
    mn_real_t radius_sigma;            /* prior std of each wheel's relative radius error, >= 0
                                          (default 0.0029: +-0.5 % uniform) */
    mn_real_t gyro_noise_radps_rthz;   /* rate noise density, >= 0 (ADXRS450: 0.015 deg/s/rtHz) */
    mn_real_t gyro_bias_sigma_radps;   /* prior of the bias left after start-up calibration, >= 0 */
    mn_real_t gyro_bias_walk_radps_rts;/* bias random walk, >= 0 */
    mn_real_t accel_noise_mps2_rthz;   /* noise density, >= 0 (ADXL355: 25 ug/rtHz) */
    mn_real_t accel_bias_sigma_mps2;   /* prior of the bias left after start-up calibration, >= 0 */
    mn_real_t accel_bias_walk_mps2_rts;/* bias random walk (temperature, slow tilt), >= 0 */
    mn_real_t accel_model_sigma_mps2;  /* reading vs the CG's planar acceleration per update:
                                          sensor lag, vibration, tilt; > 0 (default 0.05) */
    mn_real_t accel_range_mps2;        /* full scale; > 0 (ADXL355 +-2 g: 19.6) */
    mn_real_t accel_plausible_mps2;    /* |a| above this is flagged; > 0 (default 15: mu 1.5) */
    uint8_t accel_stuck_updates;       /* >= 2 (default 5) */
    mn_real_t drive_accel_sigma_mps2;  /* without accelerometer: chassis acceleration std (the
                                          velocity's random walk per update); > 0 (default 4) */
    mn_real_t gate_sigmas;             /* wheel innovation gate, in standard deviations; > 0 (3) */
    mn_real_t gate_floor_radps;        /* plus this margin; >= 0 (default 0.1) */
    uint8_t slip_hold_updates;         /* with the accelerometer, a de-weighted wheel stays so this
                                          many updates (3) */
    mn_real_t path_noise_m_rtm;        /* position noise per square root of distance travelled,
                                          each axis (rollers, floor, what the model leaves out);
                                          >= 0 (default 0.0015) */
    mn_real_t slip_path_noise_m_rtm;   /* the same per de-weighted wheel; >= 0 (default 0.0025) */
    mn_real_t creep_gain;              /* position variance added per update: gain x (r dt)^2 x
                                          mean square innovation of the wheels used; >= 0 (1) */
} mn_fused_config_t;

typedef struct mn_fused_input {
    mn_odom_input_t odom;        /* counts, gyro rate, setpoints, motor commands */
    mn_real_t gyro_dtheta_rad;   /* integral of the (bias-calibrated) gyro rate over the update */
    bool gyro_dtheta_valid;      /* false: gyro_rate_radps x dt is used */
    mn_real_t accel_mps2[2];     /* mean robot-frame x, y acceleration over the update, start-up
                                    bias removed */
    bool accel_valid;            /* false: none fitted or a dropped sample */
} mn_fused_input_t;

typedef struct mn_fused_report {
    mn_odom_report_t odom;                   /* inner odometry: residual, identifier verdict, ... */
    uint8_t deweight_mask;                   /* bit k: wheel k de-weighted this update */
    uint8_t gate_mask;                       /* bit k: wheel k outside the innovation gate */
    uint8_t slip_mask;                       /* bit k: wheel k judged slipping: de-weighted (hold
                                                excluded) with |innovation| above the identifier's
                                                residual_threshold_radps */
    uint8_t accel_status;                    /* mn_accel_status_t */
    mn_real_t innovation_radps[MN_WHEEL_COUNT]; /* measured minus predicted wheel speed */
    mn_chassis_speeds_t twist;               /* robot-frame estimate of this update */
    /* covariance, upper triangle row by row: pose (x, y, theta) field frame: xx xy xt yy yt tt;
     * twist (vx, vy, omega) robot frame: the same order */
    mn_real_t pose_cov[6];
    mn_real_t twist_cov[6];
} mn_fused_report_t;

typedef struct mn_fused {
    mn_fused_config_t cfg;
    mn_odometry_t odom;                      /* inner, MN_ODOM_SLIP_ID */
    const mn_kinematics_t *kin;              /* bound at init: must outlive the estimator */
    mn_real_t x[MN_FUSED_N];
    mn_real_t P[MN_FUSED_N][MN_FUSED_N];
    mn_real_t omega_radps;                   /* last update's mean rate (bias removed) */
    mn_real_t omega_var;                     /* its variance */
    mn_real_t prev_accel[2];
    bool have_prev_accel;
    mn_real_t last_raw_accel[2];
    uint8_t stuck_run;
    uint8_t hold[MN_WHEEL_COUNT];
    bool initialised;
} mn_fused_t;

/* Defaults for the reference robot (docs/derivations/fused.md lists where each comes from). */
mn_status_t mn_fused_config_default(mn_fused_config_t *cfg);

/* Bind to kin, validate cfg (MN_ERR_RANGE when a field is outside the range its comment gives;
 * mecanav.fused names the field), reset at pose with the counts (the pose's covariance starts at
 * 0, the velocity at rest). */
mn_status_t mn_fused_init(mn_fused_t *f, const mn_kinematics_t *kin, const mn_fused_config_t *cfg,
                          const int32_t counts[MN_WHEEL_COUNT], const mn_pose2d_t *pose);

/* Reset from the current counts to pose (at rest, pose covariance 0, priors as at init). */
mn_status_t mn_fused_reset(mn_fused_t *f, const int32_t counts[MN_WHEEL_COUNT], const mn_pose2d_t *pose);

/* One update over dt_s (> 0). report may be NULL. Bad input (NULL, dt <= 0, non-finite counts
 * path inputs as mn_odom_update, non-finite gyro_dtheta when valid) returns an error and leaves
 * the state unchanged; a bad accelerometer reading is not an error (flagged, not used). */
mn_status_t mn_fused_update(mn_fused_t *f, const mn_fused_input_t *in, mn_real_t dt_s, mn_fused_report_t *report);

/* Current pose estimate (field frame) and its covariance (upper triangle as in the report;
 * cov may be NULL). */
mn_status_t mn_fused_get_pose(const mn_fused_t *f, mn_pose2d_t *pose, mn_real_t cov[6]);

#endif /* MECANAV_ODOM_FUSED_H */
