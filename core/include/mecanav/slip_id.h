/*
 * mecanav/slip_id.h - names the slipping wheel of a four-wheel holonomic drive.
 *
 * The gyro and the kinematic residual can only tell which DIAGONAL PAIR slipped (the paper's
 * erratum, docs/derivations/kinematics.md: the two triplets that contain the other complete
 * diagonal pair give the same rotation, so two triplets always match the gyro). With the gyro's
 * rotation the wheels of a diagonal pair (equal translation rows) must agree with each other; their
 * discrepancy is that pair's slip, so each pair is judged on its own and one slipping wheel per
 * pair (e.g. both front wheels under hard acceleration, or one side on a wet patch) is handled.
 * Inside a pair the identifier uses what the paper's hardware has, in this order (method,
 * derivation and limits: docs/derivations/slip.md):
 *   1. torque direction: a slipping wheel spins away from the ground in the direction of the torque
 *      its motor applies (faster under acceleration, slower under braking). The torque comes from
 *      the motor command and a DC-motor model (duty - speed / free speed). When both candidates
 *      slip in their torque's sense, the one pushed harder (larger |torque|) is named.
 *   2. (optional, off by default) load transfer: the wheel the chassis acceleration unloads.
 *   3. tracking (no motor command): the candidate nearest its RPM setpoint (a wheel that lost grip
 *      is brought to its setpoint by the fast RPM loop while the gripping wheels lag).
 *   4. history: when the cues above are ambiguous, the wheel named in the recent past is kept
 *      (hysteresis of hold_updates updates).
 * Then it negates the slip: the translation from the gripping wheel(s) of each pair and the gyro's
 * rotation (for a single slip this is the triplet that excludes the named wheel). Layouts without
 * two parallel pairs, or updates without a valid gyro, use the single-slip rule on the residual:
 * candidates from the gyro mismatch of the four triplets, same cues, triplet without the wheel.
 *
 * The identifier is stateless except for its short history; all matrices come from
 * mn_kinematics_t (precomputed, robot frame). No trig, no division in mn_slip_id_update().
 */
#ifndef MECANAV_SLIP_ID_H
#define MECANAV_SLIP_ID_H

#include "mecanav/mn_types.h"
#include "mecanav/kinematics.h"

/* Which cue decided the named wheel. */
typedef enum mn_slip_evidence {
    MN_SLIP_EV_NONE = 0,     /* no slip detected (|residual| below threshold) */
    MN_SLIP_EV_GYRO = 1,     /* a single triplet matches the gyro (layouts without diagonal ambiguity) */
    MN_SLIP_EV_TORQUE = 2,   /* exactly one candidate slips in the direction of its torque */
    MN_SLIP_EV_TRACKING = 3, /* smallest chassis tracking error once the candidate's slip is removed */
    MN_SLIP_EV_HISTORY = 4,  /* ambiguous now; kept the wheel named in the recent past */
    MN_SLIP_EV_NO_INFO = 5,  /* slip detected but no gyro / setpoints: wheel not named */
    MN_SLIP_EV_LOAD = 6,     /* load transfer: the wheel the chassis acceleration unloads */
    MN_SLIP_EV_TORQUE_MAG = 7 /* both slip in their torque's sense: the wheel pushed harder */
} mn_slip_evidence_t;

/* Tuning. mn_slip_config_default() gives values for the reference robot (docs/plant.md). */
typedef struct mn_slip_config {
    mn_real_t residual_threshold_radps; /* |residual| above this means slip; > 0 (default 0.5) */
    mn_real_t pair_threshold_radps;     /* |pair discrepancy| above this means one wheel of the
                                           pair slips, in rad/s of wheel; > 0 (default 1.0) */
    mn_real_t gyro_tolerance_radps;     /* triplets whose rotation is within this of the best gyro
                                           match are candidates; > 0 (default 0.05) */
    mn_real_t wheel_free_speed_radps;   /* wheel speed at duty 1 and no load (motor model);
                                           0 = no motor model, torque sign from tracking error.
                                           Default: 7580 rpm / 15 = 52.9 rad/s */
    mn_real_t torque_deadband;          /* |duty - w/w_free| (or |tracking error| / free speed) below
                                           this: torque sign unknown; >= 0 (default 0.02) */
    uint8_t hold_updates;               /* hysteresis length in updates (default 5) */
    mn_real_t load_accel_mps2;          /* load-transfer cue: used when the estimated chassis
                                           acceleration exceeds this (m/s^2); 0 = cue off
                                           (default 0: off) */
} mn_slip_config_t;

/* What the identifier sees in one update. Wheel order FL, FR, RL, RR. */
typedef struct mn_slip_obs {
    mn_real_t wheel_radps[MN_WHEEL_COUNT];    /* measured wheel speeds */
    mn_real_t gyro_rate_radps;                /* yaw rate, counter-clockwise positive */
    bool gyro_valid;
    mn_real_t setpoint_radps[MN_WHEEL_COUNT]; /* RPM loop setpoints (as wheel rad/s) */
    bool setpoint_valid;
    mn_real_t motor_cmd[MN_WHEEL_COUNT];      /* motor command, duty -1..1 */
    bool motor_cmd_valid;
    mn_real_t dt_s;                           /* time since the previous observation (0 = unknown:
                                                 no acceleration estimate, no load-transfer cue) */
} mn_slip_obs_t;

/* Verdict of one update. */
typedef struct mn_slip_verdict {
    mn_real_t residual_radps;                      /* n . w (kinematics.h), 0 when consistent */
    mn_real_t triplet_omega_radps[MN_WHEEL_COUNT]; /* rotation rate from the triplet without wheel k */
    mn_real_t gyro_mismatch_radps[MN_WHEEL_COUNT]; /* triplet_omega - gyro (0 when gyro invalid) */
    uint8_t candidate_mask;                        /* bit k: wheel k is consistent with gyro + residual */
    uint8_t slip_mask;                             /* bit k: wheel k judged slipping */
    int8_t slip_wheel;                             /* named wheel 0..3, or -1 */
    uint8_t evidence;                              /* mn_slip_evidence_t */
    mn_real_t slip_radps;                          /* estimated slip speed of the named wheel
                                                      (measured minus ground-consistent), 0 if none */
    mn_real_t pair_discrepancy_radps[2];           /* pairwise mode: slip seen in each diagonal pair
                                                      (0 in the single-slip rule) */
    mn_chassis_speeds_t chassis;                   /* robot-frame chassis speeds with the slip negated;
                                                      omega from the gyro in pairwise mode, from the
                                                      wheels otherwise */
} mn_slip_verdict_t;

/* Identifier state: configuration, precomputed 1/n_k and the short history. */
typedef struct mn_slip_id {
    mn_slip_config_t cfg;
    mn_real_t inv_null[MN_WHEEL_COUNT]; /* 1 / n_k, 0 where the residual cannot see wheel k */
    mn_real_t inv_free_speed;           /* 1 / wheel_free_speed_radps, 0 without motor model */
    int8_t last_wheel;                  /* wheel named recently, -1 */
    uint8_t hold_left;                  /* updates left in which last_wheel is kept */
    /* Pairwise mode (layouts with two pairs of wheels whose translation rows are parallel, e.g.
     * the mecanum diagonals FL-RR and FR-RL): precomputed at init. */
    bool pairwise;
    uint8_t pair[2][2];                 /* wheel indices i, j of each pair */
    mn_real_t pair_lambda[2];           /* row_j = lambda row_i (translation part of kin->inv) */
    mn_real_t pair_inv_lambda[2];
    mn_real_t pair_solve[2][2];         /* inverse of [row_i(pair 0); row_i(pair 1)] */
    mn_real_t pair_c[2];                /* discrepancy d = (w_j - lambda w_i) - c g */
    mn_real_t pair_e[2];                /* pair's mean translation = (w_i + w_j/lambda)/2 - e g */
    bool pair_unit[2];                  /* lambda == 1: no multiply */
    int8_t pair_tri[2];                 /* triplet k whose gyro mismatch gives the pair's
                                           discrepancy d = c mismatch_k, or -1 */
    bool pair_ls;                       /* no wheel named: the verdict's translation is the
                                           least-squares one (set at init, see slip_id.c) */
    mn_real_t pair_q[2][2];             /* pair_ls: naming wheel i (j) of pair p adds (subtracts)
                                           pair_q[p] d_p to the least-squares (vx, vy) */
    int8_t pair_last[2];                /* history per pair */
    uint8_t pair_hold[2];
    /* Load transfer: wheel c unloads by ~ a_x load_x[c] + a_y load_y[c] (x_c / sum x^2, ...). */
    mn_real_t load_x[MN_WHEEL_COUNT];
    mn_real_t load_y[MN_WHEEL_COUNT];
    mn_real_t prev_vx_mps, prev_vy_mps; /* previous chassis estimate (pairwise mode) */
    bool have_prev;
    bool initialised;
} mn_slip_id_t;

/* Defaults for the reference robot. */
mn_status_t mn_slip_config_default(mn_slip_config_t *cfg);

/* Validate cfg and bind to the layout kin (not stored: pass it to every update). */
mn_status_t mn_slip_id_init(mn_slip_id_t *sid, const mn_kinematics_t *kin, const mn_slip_config_t *cfg);

/* Forget the history. */
mn_status_t mn_slip_id_reset(mn_slip_id_t *sid);

/* One identification step. Bad input (NULL, non-finite values, |duty| > 1 when valid) returns an
 * error and leaves sid and out unchanged. */
mn_status_t mn_slip_id_update(mn_slip_id_t *sid, const mn_kinematics_t *kin, const mn_slip_obs_t *obs,
                              mn_slip_verdict_t *out);

#endif /* MECANAV_SLIP_ID_H */
