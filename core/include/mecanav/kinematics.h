/*
 * mecanav/kinematics.h - four-wheel holonomic drive kinematics for any layout.
 *
 * A wheel is described by where it touches the floor, the direction it rolls, the angle of its
 * rollers and its radius. For wheel i at p_i = (x_i, y_i) with drive direction d_i and roller
 * axis a_i (the direction in which the roller cannot slide; a_i is d_i rotated by the roller angle
 * gamma_i), the hub velocity v_i = (vx - omega*y_i, vy + omega*x_i) and the no-slip constraint
 * a_i . v_i = r_i * omega_i * (d_i . a_i) give
 *
 *     omega_i = (a_i . v_i) / (r_i cos(gamma_i))                                  (inverse)
 *
 * The paper's V_n is a_i . v_i (the hub velocity along the roller axis). Derivation and the map
 * from the paper's V1..V4 to the wheel order: docs/derivations/kinematics.md.
 *
 * Standard mecanum "X" layout (seen from above), half wheelbase lx, half track ly, radius r:
 *   w_fl = (vx - vy - (lx+ly) w)/r   w_fr = (vx + vy + (lx+ly) w)/r
 *   w_rl = (vx + vy - (lx+ly) w)/r   w_rr = (vx - vy + (lx+ly) w)/r
 * i.e. roller angles -pi/4 (FL), +pi/4 (FR), +pi/4 (RL), -pi/4 (RR), drive direction 0.
 *
 * All matrices are constant in the robot frame and precomputed by mn_kin_init(); solve in the
 * robot frame, then rotate by the heading once (odometry does that).
 */
#ifndef MECANAV_KINEMATICS_H
#define MECANAV_KINEMATICS_H

#include "mecanav/mn_types.h"

/* Geometry of one wheel, robot frame. */
typedef struct mn_wheel_geom {
    mn_real_t x_m;              /* contact point, forward of the robot's origin */
    mn_real_t y_m;              /* contact point, left of the robot's origin */
    mn_real_t drive_angle_rad;  /* direction the wheel rolls, from robot +x (0 for mecanum) */
    mn_real_t roller_angle_rad; /* roller axis from the drive direction, |gamma| < pi/2 (0 = plain wheel) */
    mn_real_t radius_m;         /* > 0 */
} mn_wheel_geom_t;

/* Chassis velocity in the robot frame. */
typedef struct mn_chassis_speeds {
    mn_real_t vx_mps;
    mn_real_t vy_mps;
    mn_real_t omega_radps;
} mn_chassis_speeds_t;

/* Wheel angular speeds, wheel order FL, FR, RL, RR; positive drives the robot along d_i. */
typedef struct mn_wheel_speeds {
    mn_real_t w_radps[MN_WHEEL_COUNT];
} mn_wheel_speeds_t;

/* Precomputed kinematics of one layout. Treat as read-only after mn_kin_init(). */
typedef struct mn_kinematics {
    mn_wheel_geom_t wheel[MN_WHEEL_COUNT];
    mn_real_t inv[MN_WHEEL_COUNT][3];  /* wheel rad/s per (vx m/s, vy m/s, omega rad/s) */
    mn_real_t fwd[3][MN_WHEEL_COUNT];  /* least-squares pseudo-inverse of inv */
    /* triplet[k]: chassis speeds from the three wheels other than k; column k is zero. */
    mn_real_t triplet[MN_WHEEL_COUNT][3][MN_WHEEL_COUNT];
    /* Unit left null vector n of inv (n . inv = 0); residual = n . w, zero for consistent speeds.
     * Sign: the first non-zero component is positive. Standard layout: (1, 1, -1, -1)/2. */
    mn_real_t null_vec[MN_WHEEL_COUNT];
    /* Bit k set when triplet k (all wheels but k) can observe the chassis motion. */
    uint8_t triplet_mask;
    /* Bit c set when column c of inv is +-inv_abs[c] in every row (the mecanum X pattern has all
     * three): mn_kin_inverse then multiplies once per column instead of once per wheel, with the
     * same result bit for bit. Bit i of inv_neg[c]: inv[i][c] = -inv_abs[c]. */
    uint8_t inv_shared;
    uint8_t inv_neg[3];
    mn_real_t inv_abs[3];
} mn_kinematics_t;

/* Build the matrices of a layout. MN_ERR_NONFINITE for NaN/inf, MN_ERR_RANGE for radius <= 0 or
 * |roller angle| >= pi/2, MN_ERR_SINGULAR when the four wheels cannot observe (vx, vy, omega).
 * A triplet that alone cannot observe the motion is not an error: its bit in triplet_mask is clear
 * and mn_kin_forward_triplet() refuses it. On error *kin is unchanged. */
mn_status_t mn_kin_init(mn_kinematics_t *kin, const mn_wheel_geom_t wheels[MN_WHEEL_COUNT]);

/* The paper's layout: standard mecanum X pattern with half wheelbase lx_m, half track ly_m. */
mn_status_t mn_kin_init_mecanum(mn_kinematics_t *kin, mn_real_t lx_m, mn_real_t ly_m, mn_real_t radius_m);

/* Chassis speeds -> wheel speeds. */
mn_status_t mn_kin_inverse(const mn_kinematics_t *kin, const mn_chassis_speeds_t *chassis, mn_wheel_speeds_t *wheels);

/* Wheel speeds -> chassis speeds by least squares over all four wheels. */
mn_status_t mn_kin_forward(const mn_kinematics_t *kin, const mn_wheel_speeds_t *wheels, mn_chassis_speeds_t *chassis);

/* Wheel speeds -> chassis speeds from the three wheels other than excluded_wheel (0..3).
 * MN_ERR_RANGE for excluded_wheel > 3, MN_ERR_SINGULAR when that triplet is not in triplet_mask. */
mn_status_t mn_kin_forward_triplet(const mn_kinematics_t *kin, const mn_wheel_speeds_t *wheels,
                                   uint8_t excluded_wheel, mn_chassis_speeds_t *chassis);

/* Consistency residual n . w in rad/s (0 when the four speeds fit one rigid motion). */
mn_status_t mn_kin_residual(const mn_kinematics_t *kin, const mn_wheel_speeds_t *wheels, mn_real_t *residual_radps);

/* Scale all four speeds by one factor so that none exceeds max_radps (> 0): keeps the direction
 * of motion. in and out may alias. */
mn_status_t mn_kin_desaturate(const mn_wheel_speeds_t *in, mn_real_t max_radps, mn_wheel_speeds_t *out);

#endif /* MECANAV_KINEMATICS_H */
