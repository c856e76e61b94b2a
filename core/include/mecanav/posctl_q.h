/*
 * mecanav/posctl_q.h - fixed-point twin of the position controller (mecanav/posctl.h) for the
 * 8-bit master, with integers only in the step.
 *
 * Twin contract
 *   Same law as   mecanav/posctl.h: waypoint advance, stop points, pass-through, arrival latch,
 *                 profile P with its square-root braking piece, cross-track gain, |v| <= vmax,
 *                 vector acceleration limit with cross-track priority, heading profile and alpha
 *                 limit, field -> robot rotation, inverse kinematics, desaturation scaling the
 *                 stored command. The configuration, its validation and the path bookkeeping are
 *                 the float module's (an mn_posctl_t is embedded; its index and mode follow the
 *                 twin's, so mn_posctl_reference() works on it); what the step needs is converted
 *                 to integers at init, set_config and set_path.
 *   Differs in    formats (names carry them): the pose in those of mecanav/fixed.h (mn_qpose_t:
 *                 2^-16 m, binary angle, cos/sin Q14 carried by the odometry); positions and
 *                 distances _q16m (2^-16 m), speeds _q16mps and rates _q16radps (2^-16 m/s, rad/s),
 *                 profile outputs and the robot-frame command in 2^-12, headings _bam, unit
 *                 vectors and cos/sin Q14, gains Q10 (2^-10 /s), wheel speeds 2^-23 rad/s inside;
 *                 the wheel setpoints leave the step as int32 2^-16 rad/s (wheel_q16radps, rounded
 *                 from 2^-23; mn_posctlq_output_to_float converts with mn_q_to_real);
 *                 saturation: none in the law's range; outside the ranges below the twin refuses
 *                 (MN_ERR_RANGE) instead;
 *                 rounding: unit vectors to Q14 shortened until |u| <= 1, the |v| clamp by Newton
 *                 steps landing at or below vmax, the desaturation factor rounded down (no wheel
 *                 above wheel_max), every other product rounded to nearest.
 *   Error bound   on the same poses, on steps where both are on the same segment and in the same
 *                 mode: per chassis-command component 5.5e-3 m/s (errors s, c, d 4e-4 m through
 *                 slopes <= 4 /s, 8.4e-4 m/s of speed quantisation, 1.5e-5 m/s per
 *                 acceleration-limited step over at most 200 of them), i.e. the wheel setpoints
 *                 within 0.18 rad/s for the reference robot (lx 0.22, ly 0.25, r 0.0762 m: 1.4 % of
 *                 the 13 rad/s of 1 m/s); waypoint events at most 2 steps apart; the reference
 *                 pose within 1 mm and 1e-6 rad. Derivation: docs/derivations/posctl_q.md.
 *   Tested by     tests/c/core/test_posctl_q.c: the wheels within that bound at every step of a
 *                 lockstep run on the float controller's plant with pose noise from a seed
 *                 (tests/c/core/diff_harness.h, shared by the twins' differential tests), closed
 *                 loops of both (the same waypoint sequence, arrival within 2 steps), the profiles
 *                 against their formulas, the limits, stop, bad input.
 *
 * Ranges (MN_ERR_RANGE beyond them, state untouched), on top of mn_posctl_check_config():
 *   init / set_config: vmax_mps <= 4, omega_max_radps < 8; 1/32 <= k_pos, k_cross, k_heading < 32 /s;
 *     vmax^2 + (amax / k_pos)^2 < 240 (m/s)^2 when the square-root piece is reachable
 *     (vmax > amax / k_pos), the same for omega_max, alpha_max, k_heading;
 *     2^-16 m/s <= amax dt < 0.25 m/s, 2^-16 rad/s <= alpha_max dt < 64 rad/s;
 *     pos_tol_m < 0.5; heading_tol_rad < pi; wheel_max_radps < 200;
 *     2 vmax (|inv[.][0]| + |inv[.][1]|) + 2 omega_max |inv[.][2]| < 250 rad/s; amax, alpha_max < 2^19;
 *     dt_s > 0 (fixed at init: the limits per step are precomputed for it).
 *   init: the layout must be a mecanum-type one, every column of kin->inv of one magnitude in
 *     all four rows (kin->inv_shared == 7, as mn_kin_init_mecanum gives) with that magnitude
 *     < 16 for vx, vy (wheel rad/s per m/s) and < 8 for omega; any other layout is MN_ERR_RANGE: use mn_posctl_*.
 *   set_path: every coordinate (current pose and waypoints) |x|, |y| < MN_POSCTLQ_COORD_MAX_M,
 *     total path length <= MN_POSCTLQ_PATH_MAX_M.
 *   step: |x|, |y| < MN_POSCTLQ_COORD_MAX_M; cos^2 + sin^2 within 0.98..1.02 (Q14);
 *     |cross-track error| <= min(500 m, 4096 m/s / k_cross).
 */
#ifndef MECANAV_POSCTL_Q_H
#define MECANAV_POSCTL_Q_H

#include "mecanav/fixed.h"
#include "mecanav/kinematics.h"
#include "mecanav/mn_types.h"
#include "mecanav/pose.h"
#include "mecanav/posctl.h"

#define MN_POSCTLQ_COORD_MAX_M 4096 /* |x|, |y| of poses and waypoints, m */
#define MN_POSCTLQ_PATH_MAX_M 4096  /* total length of a path, m */

/* One speed profile min(vmax, P(|x|; a, k)) in integers (along-track: x in 2^-16 m, speed in
 * 2^-12 m/s; heading: x in 2^-16 rad, rate in 2^-12 rad/s). */
typedef struct mn_posctlq_profile {
    int16_t vmax_q12;    /* cap, 2^-12 */
    int32_t cruise_q16;  /* |x| from which the profile gives vmax */
    int32_t lin_q16;     /* a / k^2: end of the linear piece */
    uint32_t two_a_q12;  /* 2 a, 2^-12 */
    uint32_t sq_off_q24; /* (a / k)^2, 2^-24 */
    uint32_t vmax2_q24;  /* vmax^2, 2^-24 */
    int16_t k_q10;       /* k, 2^-10 /s */
} mn_posctlq_profile_t;

/* State. Read-only for callers; change it only through the functions below. */
typedef struct mn_posctlq {
    mn_posctl_t pc;                 /* float bookkeeping (config, path, stop points, index, mode) */
    mn_real_t dt_s;                 /* the fixed step */
    mn_posctlq_profile_t along;     /* along-track profile */
    mn_posctlq_profile_t heading;   /* heading profile */
    int16_t k_cross_q10;
    uint32_t head_cruise_bam;       /* heading profile's cruise and linear thresholds, binary angle */
    uint32_t head_lin_bam;
    int16_t k_heading_bam;          /* k_heading 2 pi 2^6: (|e| >> 10) k 2^-16 = k |e| in 2^-12 rad/s */
    int32_t cross_max_q16m;         /* |c| beyond which the step refuses */
    int32_t pos_tol_q16m;
    uint32_t pos_tol2_q32;          /* pos_tol^2, 2^-32 m^2 */
    uint32_t heading_tol_bam;
    uint32_t vmax2_lim_q24;         /* vmax^2 + one 2^-12 m/s quantum of |v|, 2^-24 (m/s)^2 */
    uint32_t vclamp_v2max_q24;      /* 1.25 vmax^2: up to here |v| is clamped by Newton steps */
    uint16_t vclamp_inv;            /* ceil(2^28 / (vmax^2 >> vclamp_shift)) */
    uint8_t vclamp_shift;           /* vmax^2 (2^-24) >> this is in [2^14, 2^15); 0xFF: no Newton */
    int32_t dv_max_q16mps;          /* amax dt */
    uint32_t dv_max2_q32;           /* (amax dt)^2 */
    int32_t dw_max_q16radps;        /* alpha_max dt */
    int32_t wheel_max_q23radps;     /* wheel speeds in the step: 2^-23 rad/s */
    int16_t inv_gain[3];            /* |kin->inv[.][c]|: vx, vy 2^-11, omega 2^-12 */
    mn_real_t inv_abs[3];           /* the same in float (range checks of set_config) */
    uint8_t wheel_sel[MN_WHEEL_COUNT]; /* wheel i = (bit 0 ? -1 : 1) (bit 1 ? vx - vy : vx + vy) +-(bit 2) w,
                                          with the columns' gains (from kin->inv_neg) */
    int32_t start_x_q16m;           /* A of segment 0 */
    int32_t start_y_q16m;
    int32_t wp_x_q16m[MN_POSCTL_MAX_WAYPOINTS];      /* B of segment i */
    int32_t wp_y_q16m[MN_POSCTL_MAX_WAYPOINTS];
    uint32_t wp_theta_bam[MN_POSCTL_MAX_WAYPOINTS];
    int16_t seg_ux_q14[MN_POSCTL_MAX_WAYPOINTS];     /* unit vector, |u|^2 <= 1 after rounding */
    int16_t seg_uy_q14[MN_POSCTL_MAX_WAYPOINTS];
    int32_t seg_len_q16m[MN_POSCTL_MAX_WAYPOINTS];
    int32_t to_stop_q16m[MN_POSCTL_MAX_WAYPOINTS];   /* path length from wp[i] to the next stop */
    uint8_t is_stop[MN_POSCTL_MAX_WAYPOINTS];       /* bit i of pc.stop_mask */
    int32_t vfx_q16mps;             /* last velocity command, field frame */
    int32_t vfy_q16mps;
    int32_t omega_q16radps;         /* last rate command */
} mn_posctlq_t;

typedef struct mn_posctlq_output {
    int32_t wheel_q16radps[MN_WHEEL_COUNT]; /* wheel setpoints, 2^-16 rad/s, after desaturation
                                             * (rounded from the controller's 2^-23) */
    int32_t vx_q16mps;              /* chassis command, robot frame, as sent */
    int32_t vy_q16mps;
    int32_t omega_q16radps;
    int32_t along_q16m;             /* s on the current segment */
    int32_t cross_q16m;             /* c, + = left of the segment */
    int32_t dist_to_stop_q16m;      /* d */
    int32_t heading_err_bam;        /* e, signed binary angle (2^31 = pi) */
    uint8_t target_index;           /* waypoint B of the current segment */
    uint8_t mode;                   /* mn_posctl_mode_t */
    bool arrived;
    bool desaturated;               /* the wheels were scaled to wheel_max this step */
} mn_posctlq_output_t;

/* Validate cfg (mn_posctl_check_config and the ranges above), bind kin (mecanum-type layout, see
 * above), fix the step dt_s, start idle. MN_ERR_NULL, MN_ERR_NONFINITE, MN_ERR_RANGE; q untouched
 * on error. */
mn_status_t mn_posctlq_init(mn_posctlq_t *q, const mn_posctl_config_t *cfg, const mn_kinematics_t *kin,
                            mn_real_t dt_s);

/* Replace the configuration; path and command are kept (as mn_posctl_set_config). On error the
 * previous configuration is kept. */
mn_status_t mn_posctlq_set_config(mn_posctlq_t *q, const mn_posctl_config_t *cfg);

/* Follow count (1..MN_POSCTL_MAX_WAYPOINTS) waypoints from the current pose (as
 * mn_posctl_set_path; the last command is kept). MN_ERR_NULL, MN_ERR_NONFINITE, MN_ERR_RANGE
 * (count, coordinates, path length); q untouched on error. */
mn_status_t mn_posctlq_set_path(mn_posctlq_t *q, const mn_pose2d_t *current, const mn_pose2d_t *waypoints,
                                uint8_t count);

/* Idle: zero output from the next step, command cleared, path kept. */
mn_status_t mn_posctlq_stop(mn_posctlq_t *q);

/* One control step of the fixed dt. MN_ERR_NULL, MN_ERR_RANGE (pose or cross-track error out of
 * range, not a cos/sin pair); on error the state and *out are unchanged. */
mn_status_t mn_posctlq_step(mn_posctlq_t *q, const mn_qpose_t *pose, mn_posctlq_output_t *out);

/* The output as the float module's (telemetry, tests): chassis, wheels, RPM, errors. */
mn_status_t mn_posctlq_output_to_float(const mn_posctlq_t *q, const mn_posctlq_output_t *out,
                                       mn_posctl_output_t *f);

/* Reference pose of the last step (mn_posctl_reference on the embedded controller). */
mn_status_t mn_posctlq_reference(const mn_posctlq_t *q, const mn_posctlq_output_t *out, mn_pose2d_t *ref);

#endif /* MECANAV_POSCTL_Q_H */
