/*
 * mecanav/calibration.h - experimental rotation radius R (paper section III.B) as a least-squares
 * fit over a whole run.
 *
 * The paper's R is (lx+ly)/sqrt(2) for the mecanum X layout (docs/derivations/kinematics.md).
 * In a no-slip spin the wheels give R*w_n (a combination of measured wheel speeds that does not
 * depend on R), the gyro gives w_gyro, and R = R*w_n / w_gyro. With a nominal R0 the wheels'
 * rotation estimate is w_n = (R*w_n) / R0, so the fit is the scale k of the model
 * w_n = k * w_gyro  and R = k * R0. One sample per update is accumulated incrementally (no heap,
 * numerically stable running form of the regression through the origin); the result reports k, R,
 * the RMS residual of the fit and the sample count. Derivation: docs/derivations/odometry.md
 * (calibration section).
 */
#ifndef MECANAV_CALIBRATION_H
#define MECANAV_CALIBRATION_H

#include "mecanav/mn_types.h"
#include "mecanav/kinematics.h"

typedef struct mn_calib_r {
    mn_real_t r0_m;      /* nominal R of the kinematics used to compute w_n */
    uint32_t count;      /* samples accumulated */
    mn_real_t sum_gg;    /* sum of w_gyro^2 */
    mn_real_t k;         /* running least-squares scale */
    mn_real_t sse;       /* running sum of squared residuals of w_n - k w_gyro, (rad/s)^2 */
    bool initialised;
} mn_calib_r_t;

typedef struct mn_calib_r_result {
    mn_real_t scale;            /* k = w_n / w_gyro, dimensionless (1 when R0 is right) */
    mn_real_t r_m;              /* fitted R = k * R0 */
    mn_real_t rms_residual_radps; /* sqrt(sse / count) in w_n units */
    mn_real_t rms_residual_mps;   /* the same in R*w units: R0 * rms_residual_radps */
    uint32_t count;
} mn_calib_r_result_t;

/* Start a fit. r0_m > 0: the R the kinematics were built with ((lx+ly)/sqrt2 for mecanum X). */
mn_status_t mn_calib_r_init(mn_calib_r_t *cal, mn_real_t r0_m);

/* Add one sample: rotation from the wheels (least squares over the four wheels, rad/s) and gyro. */
mn_status_t mn_calib_r_add(mn_calib_r_t *cal, mn_real_t omega_wheels_radps, mn_real_t omega_gyro_radps);

/* Add one sample from measured wheel speeds: omega from kin's least-squares forward kinematics. */
mn_status_t mn_calib_r_add_wheels(mn_calib_r_t *cal, const mn_kinematics_t *kin, const mn_wheel_speeds_t *wheels,
                                  mn_real_t omega_gyro_radps);

/* The fit so far. MN_ERR_STATE until a sample with omega_gyro != 0 was added. */
mn_status_t mn_calib_r_result(const mn_calib_r_t *cal, mn_calib_r_result_t *out);

#endif /* MECANAV_CALIBRATION_H */
