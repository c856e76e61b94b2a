/*
 * mecanav/posctl.h - position controller in the field frame: go-to-pose and waypoint following.
 *
 * The path is a polyline: segment 0 runs from the pose given to mn_posctl_set_path() (the robot's
 * pose when the path is set) to waypoint 0, segment i from waypoint i-1 to waypoint i. Each
 * waypoint also carries the heading the robot should have there. Up to MN_POSCTL_MAX_WAYPOINTS,
 * stored in the controller (no heap).
 *
 * Stop points: the last waypoint, every waypoint where the path turns by more than corner_max_rad,
 * and the ends of zero-length segments (pure rotations). The robot decelerates to rest at a stop
 * point and moves on once it is there within pos_tol_m and heading_tol_rad; at the other
 * waypoints it passes through when its projection on the segment reaches the waypoint.
 *
 * One step (pose from odometry, dt_s > 0), with A -> B the current segment, t its unit vector
 * (field x for a zero-length segment) and n = t rotated +90 degrees:
 *   along s = (p - A).t, cross c = (p - A).n, d = (|AB| - s) + path length from B to the next
 *   stop point (negative once past a stop point: the robot comes back).
 *   along-track target speed  v_t = sign(d) min(vmax, P(|d|; amax, k_pos))
 *   with the braking profile  P(x; a, k) = k x                           for x <= a / k^2,
 *                                          sqrt(2 a x - (a / k)^2)       beyond
 *                             (trapezoidal profile: cruise at vmax, brake at amax to stop at the
 *                             stop point, linear position feedback in the last a / k^2 metres;
 *                             P is continuous with slope k where the pieces meet, and following it
 *                             never needs a deceleration above a (dP/dt = -P' P <= a on both
 *                             pieces): a robot on the profile, late or not, keeps the command
 *                             inside its rate limit, so the position feedback stays active while
 *                             braking and a late robot is slowed rather than overshooting)
 *   cross-track target speed  v_n = -k_cross c
 *   heading error e = wrap(theta_B - theta), target rate
 *                             w_t = sign(e) min(omega_max, P(|e|; alpha_max, k_heading))
 *   The field-frame velocity target (v_t t + v_n n) is limited to |v| <= vmax, then the change
 *   from the previous command is limited to |dv| <= amax dt (a vector limit: it also covers
 *   corners and cross-track corrections), the cross-track part of the change first and the
 *   along-track part within what is left; the rate command likewise to |dw| <= alpha_max dt.
 *   Field -> robot frame by the heading, then mn_kin_inverse() and mn_kin_desaturate() to wheel
 *   setpoints no faster than wheel_max_radps (if desaturation scales the wheels, the stored
 *   command is scaled by the same factor, so the next step's limits start from what was sent).
 *
 * Arrival: `arrived` becomes true when the robot is within the tolerances of the last waypoint;
 * the controller then keeps holding that pose with the same law (no step to zero). mn_posctl_stop()
 * switches to idle: zero output at once (an emergency stop, not profiled).
 *
 * Units: m, rad, s; chassis speeds in the robot frame (x forward, y left); wheel setpoints in
 * rad/s and RPM of the wheel, wheel order FL, FR, RL, RR.
 */
#ifndef MECANAV_POSCTL_H
#define MECANAV_POSCTL_H

#include "mecanav/kinematics.h"
#include "mecanav/mn_types.h"
#include "mecanav/pose.h"

enum { MN_POSCTL_MAX_WAYPOINTS = 16 };

typedef enum mn_posctl_mode {
    MN_POSCTL_IDLE = 0,    /* no path, or stopped: zero output */
    MN_POSCTL_RUNNING = 1, /* following the path */
    MN_POSCTL_ARRIVED = 2  /* reached the last waypoint; holding it */
} mn_posctl_mode_t;

typedef struct mn_posctl_config {
    mn_real_t vmax_mps;          /* > 0, path speed limit (also caps |v| of the whole command) */
    mn_real_t amax_mps2;         /* > 0, limit of |change of the velocity command| per second */
    mn_real_t omega_max_radps;   /* > 0 */
    mn_real_t alpha_max_radps2;  /* > 0 */
    mn_real_t k_pos_per_s;       /* > 0, along-track position gain near stop points */
    mn_real_t k_cross_per_s;     /* > 0, cross-track gain */
    mn_real_t k_heading_per_s;   /* > 0 */
    mn_real_t pos_tol_m;         /* > 0, arrival tolerance on the distance to a stop point */
    mn_real_t heading_tol_rad;   /* > 0, arrival tolerance on |heading error| */
    mn_real_t corner_max_rad;    /* 0..pi, turns larger than this make the waypoint a stop point */
    mn_real_t wheel_max_radps;   /* > 0, desaturation limit for each wheel */
} mn_posctl_config_t;

typedef struct mn_posctl_output {
    mn_chassis_speeds_t chassis;       /* robot frame, as sent (after desaturation) */
    mn_wheel_speeds_t wheels;          /* rad/s setpoints, after desaturation */
    mn_real_t wheel_rpm[MN_WHEEL_COUNT];
    mn_real_t along_m;                 /* s on the current segment */
    mn_real_t cross_m;                 /* c, + = left of the segment */
    mn_real_t dist_to_stop_m;          /* d */
    mn_real_t heading_err_rad;         /* e */
    uint8_t target_index;              /* waypoint B of the current segment */
    uint8_t mode;                      /* mn_posctl_mode_t */
    bool arrived;
    bool desaturated;                  /* mn_kin_desaturate scaled the wheels this step */
} mn_posctl_output_t;

/* State. Read-only for callers; change it only through the functions below. */
typedef struct mn_posctl {
    mn_posctl_config_t cfg;
    mn_real_t cos_corner;                       /* cos(corner_max_rad) */
    mn_real_t pos_tol2;                         /* derived from cfg: pos_tol^2, vmax^2, 2 amax, 2 alpha */
    mn_real_t vmax2;
    mn_real_t two_amax;
    mn_real_t two_alpha;
    mn_real_t omega_max2;                       /* omega_max^2 */
    mn_real_t lin_d_m;                          /* amax / k_pos^2: end of the linear zone */
    mn_real_t sq_off_m2ps2;                     /* (amax / k_pos)^2 */
    mn_real_t lin_e_rad;                        /* the same for the heading */
    mn_real_t sq_off_rad2ps2;
    mn_real_t cruise_d_m;                       /* |d| from which the profile gives vmax */
    mn_real_t cruise_e_rad;                     /* |e| from which it gives omega_max */
    mn_real_t dt_cached_s;                      /* per-dt limits below valid for this dt (0 = none) */
    mn_real_t dv_max;                           /* amax dt */
    mn_real_t dv_max2;
    mn_real_t dw_max;                           /* alpha_max dt */
    const mn_kinematics_t *kin;                 /* bound at init, must outlive the controller */
    mn_pose2d_t start;                          /* A of segment 0 */
    mn_pose2d_t wp[MN_POSCTL_MAX_WAYPOINTS];
    mn_real_t seg_ux[MN_POSCTL_MAX_WAYPOINTS];  /* unit vector of the segment ending at wp[i] */
    mn_real_t seg_uy[MN_POSCTL_MAX_WAYPOINTS];
    mn_real_t seg_len_m[MN_POSCTL_MAX_WAYPOINTS];
    mn_real_t to_stop_m[MN_POSCTL_MAX_WAYPOINTS]; /* path length from wp[i] to the next stop point */
    uint16_t stop_mask;                         /* bit i: wp[i] is a stop point */
    uint8_t count;
    uint8_t index;                              /* current target waypoint */
    uint8_t mode;                               /* mn_posctl_mode_t */
    mn_real_t vfx_mps;                          /* last velocity command, field frame */
    mn_real_t vfy_mps;
    mn_real_t omega_radps;                      /* last rate command */
    bool grip_on;                               /* grip-aware limits (mn_posctl_set_grip) */
    mn_real_t a_grip_mps2;                      /* straight-ahead acceleration the floor gives */
    mn_real_t brake_share;                      /* the braking profile plans with this share of it */
} mn_posctl_t;

/* Validate cfg, bind kin (initialised by mn_kin_init*), start idle. MN_ERR_NULL,
 * MN_ERR_NONFINITE, MN_ERR_RANGE; pc untouched on error. */
mn_status_t mn_posctl_init(mn_posctl_t *pc, const mn_posctl_config_t *cfg, const mn_kinematics_t *kin);

/* Replace the configuration (validated; on error the previous one is kept). The current path
 * and command are kept; stop points are re-derived from the new corner_max_rad. */
mn_status_t mn_posctl_set_config(mn_posctl_t *pc, const mn_posctl_config_t *cfg);

/* Check a configuration (MN_OK when usable). */
mn_status_t mn_posctl_check_config(const mn_posctl_config_t *cfg);

/* Check what mn_posctl_set_path checks before it stores anything: MN_ERR_NULL, MN_ERR_RANGE for
 * count outside 1..MN_POSCTL_MAX_WAYPOINTS, MN_ERR_NONFINITE for a non-finite pose. */
mn_status_t mn_posctl_check_path(const mn_pose2d_t *current, const mn_pose2d_t *waypoints, uint8_t count);

/* Follow count (1..MN_POSCTL_MAX_WAYPOINTS) waypoints starting from the robot's current pose.
 * Headings are wrapped to [-pi, pi). Mode becomes RUNNING; the last command is kept so that a
 * new path while moving starts from the current speed. */
mn_status_t mn_posctl_set_path(mn_posctl_t *pc, const mn_pose2d_t *current, const mn_pose2d_t *waypoints,
                               uint8_t count);

/* Go to one pose: mn_posctl_set_path with a single waypoint. */
mn_status_t mn_posctl_set_goal(mn_posctl_t *pc, const mn_pose2d_t *current, const mn_pose2d_t *goal);

/* Idle: zero output from the next step, command state cleared, path kept (set a path to resume). */
mn_status_t mn_posctl_stop(mn_posctl_t *pc);

/* Grip-aware limits (traction control, docs/derivations/traction.md): with on, the acceleration
 * limit of a step is min(amax, a_grip g(phi)) for the change of the command and min(amax,
 * brake_share a_grip g(phi_seg)) for the braking profile (brake_share in (0, 1]: the profile
 * keeps a margin, so a lower grip found while braking still stops at the stop point), phi the direction of the change and phi_seg that of
 * the segment in the robot frame, g(phi) = 1 / (|cos phi| + |sin phi|): the mecanum bound (a
 * 45-degree roller wheel pushes along one axis only; 0.71 mu g straight ahead or sideways, 0.5 mu g
 * diagonally). Off (the default): amax alone, as before. MN_ERR_NULL, MN_ERR_NONFINITE,
 * MN_ERR_RANGE (a_grip <= 0 while on); pc unchanged on error. */
mn_status_t mn_posctl_set_grip(mn_posctl_t *pc, bool on, mn_real_t a_grip_mps2, mn_real_t brake_share);

/* After a slip: the stored velocity command, if faster than the robot's measured field velocity
 * (vfx, vfy) along it, is cut to that speed (the wheels' setpoints come back to the chassis, so a
 * slipping wheel regrips). The command's direction is kept; nothing changes when the measured
 * speed along it is not lower. MN_ERR_NULL, MN_ERR_NONFINITE. */
mn_status_t mn_posctl_rewind(mn_posctl_t *pc, mn_real_t vfx_mps, mn_real_t vfy_mps);

/* One control step from the current pose estimate. MN_ERR_NULL, MN_ERR_NONFINITE,
 * MN_ERR_RANGE (dt <= 0); on error the state and *out are unchanged. */
mn_status_t mn_posctl_step(mn_posctl_t *pc, const mn_pose2d_t *pose, mn_real_t dt_s, mn_posctl_output_t *out);

/* The same step with the heading's cosine and sine given by the caller (the odometry carries
 * them: mn_odometry_t.heading_cs), which saves the controller's own sin + cos (on the ATmega2560
 * the largest single cost of the step: docs/control.md). They must be those of pose->theta_rad; a pair whose cos^2 + sin^2 is outside
 * 0.98..1.02 is MN_ERR_RANGE, non-finite MN_ERR_NONFINITE (state and *out unchanged). */
mn_status_t mn_posctl_step_cs(mn_posctl_t *pc, const mn_pose2d_t *pose, mn_real_t cos_theta, mn_real_t sin_theta,
                              mn_real_t dt_s, mn_posctl_output_t *out);

#endif /* MECANAV_POSCTL_H */
