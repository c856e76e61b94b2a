/*
 * odom_common.h - private helpers shared by odometry.c and slip_id.c (not bound to Python).
 */
#ifndef MECANAV_ODOM_COMMON_H
#define MECANAV_ODOM_COMMON_H

#include "mecanav/kinematics.h"

/* Kinematic consistency of measured wheel speeds w: residual n . w, the rotation rate of each
 * triplet (0 for a triplet not in kin->triplet_mask) and its mismatch with the gyro (0 when the
 * gyro is not valid). No checks: callers validate. */
void mn__consistency(const mn_kinematics_t *kin, const mn_real_t w[MN_WHEEL_COUNT], mn_real_t gyro_radps,
                     bool gyro_valid, mn_real_t *residual, mn_real_t omega[MN_WHEEL_COUNT],
                     mn_real_t mismatch[MN_WHEEL_COUNT]);

/* Rows 0 and 1 (vx, vy) of a 3x4 matrix applied to w. */
void mn__translation(const mn_real_t m[3][MN_WHEEL_COUNT], const mn_real_t w[MN_WHEEL_COUNT], mn_chassis_speeds_t *out);

/* The identifier after its input checks and the consistency figures: v arrives with
 * residual_radps, triplet_omega_radps and gyro_mismatch_radps filled; the rest is decided here. */
#include "mecanav/slip_id.h"
void mn__slip_id_decide(mn_slip_id_t *sid, const mn_kinematics_t *kin, const mn_slip_obs_t *obs, mn_slip_verdict_t *v);

/* All of the values finite? */
bool mn__all_finite(const mn_real_t *v, int n);

#endif /* MECANAV_ODOM_COMMON_H */
