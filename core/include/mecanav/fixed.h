/*
 * mecanav/fixed.h - fixed-point formats of the 8-bit position loop (odometry_q.h, posctl_q.h).
 *
 * The ATmega2560 has no FPU: a soft-float multiply costs ~110 cycles, a 16 x 16 -> 32 bit integer
 * multiply ~20. The master's position loop (odometry with the slip identifier, position
 * controller, two setpoint frames) must fit in 10,000 cycles, which the float modules exceed
 * about threefold (docs/derivations/fixed.md). The fixed-point twins odometry_q.h and posctl_q.h
 * therefore keep their state in these formats (their integer primitives: core/src/mn_fixed.h):
 *
 *   position   int32_t, LSB 2^-16 m (15.3 um), range [-32768, 32768) m        names: _q16m
 *   heading    uint32_t binary angle, 2^32 per turn (LSB 1.46e-9 rad),       names: _bam
 *              counter-clockwise from field +x; wraps by unsigned overflow
 *   cos, sin   int16_t Q14: 1.0 = 16384 (exactly representable), LSB 6.1e-5  names: _q14
 *
 * The float modules (odometry.h, posctl.h) are the reference: the twins reuse their
 * configuration, validation and path bookkeeping; each twin's header opens with its contract
 * (same law, what differs, error bound, which test checks it).
 */
#ifndef MECANAV_FIXED_H
#define MECANAV_FIXED_H

#include "mecanav/mn_types.h"
#include "mecanav/pose.h"

/* A pose in the fixed-point formats above, with the cosine and sine of its heading. */
typedef struct mn_qpose {
    int32_t x_q16m;     /* field frame, 2^-16 m */
    int32_t y_q16m;     /* field frame, 2^-16 m */
    uint32_t theta_bam; /* heading, 2^32 per turn */
    int16_t cos_q14;    /* cos(theta), Q14 */
    int16_t sin_q14;    /* sin(theta), Q14 */
} mn_qpose_t;

/* cos and sin of a binary angle in Q14, |error| <= 1 LSB (6.1e-5) against the exact values
 * rounded to Q14; cos^2 + sin^2 within 2 LSB of 1. Integer only (~8 16-bit multiplies). */
void mn_q_sincos(uint32_t theta_bam, int16_t *cos_q14, int16_t *sin_q14);

/* Float pose -> fixed pose (cos/sin from mn_q_sincos). MN_ERR_NULL, MN_ERR_NONFINITE,
 * MN_ERR_RANGE when |x| or |y| >= 32767 m; on error q is untouched. Not for the loop (float). */
mn_status_t mn_qpose_from_pose(const mn_pose2d_t *p, mn_qpose_t *q);

/* Fixed pose -> float pose, theta in [-pi, pi). MN_ERR_NULL. */
mn_status_t mn_qpose_to_pose(const mn_qpose_t *q, mn_pose2d_t *p);

/* v * 2^-frac_bits as mn_real_t (frac_bits <= 60): one integer-to-float conversion and an
 * exponent adjustment on the bits (no soft-float multiply). */
mn_real_t mn_q_to_real(int32_t v, uint8_t frac_bits);

/* A duty (-1..1) in Q15, truncated towards zero and saturated to +-32767 (|duty| >= 1 gives
 * +-32767); 0 for NaN. Float on the AVR: from the bits (a soft-float multiply and conversion
 * would cost ~200 cycles). */
int16_t mn_q_duty_q15(mn_real_t duty);

/* Binary angle of a heading in rad (any finite value; wrapped). 0 for non-finite input. */
uint32_t mn_q_bam_from_rad(mn_real_t theta_rad);

/* Heading of a binary angle in rad, in [-pi, pi). */
mn_real_t mn_q_rad_from_bam(uint32_t theta_bam);

#endif /* MECANAV_FIXED_H */
