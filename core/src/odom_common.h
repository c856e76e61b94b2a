/*
 * odom_common.h - private helpers shared by odometry.c and slip_id.c (not bound to Python).
 */
#ifndef MECANAV_ODOM_COMMON_H
#define MECANAV_ODOM_COMMON_H

#include "mecanav/kinematics.h"
#include "mecanav/slip_id.h"
#include "mn_math.h"

/* Kinematic consistency of measured wheel speeds w: residual n . w, the rotation rate of each
 * triplet (0 for a triplet not in kin->triplet_mask) and its mismatch with the gyro (0 when the
 * gyro is not valid). No checks: callers validate. */
void mn__consistency(const mn_kinematics_t *kin, const mn_real_t w[MN_WHEEL_COUNT], mn_real_t gyro_radps,
                     bool gyro_valid, mn_real_t *residual, mn_real_t omega[MN_WHEEL_COUNT],
                     mn_real_t mismatch[MN_WHEEL_COUNT]);

/* Rows 0 and 1 (vx, vy) of a 3x4 matrix applied to w. */
void mn__translation(const mn_real_t m[3][MN_WHEEL_COUNT], const mn_real_t w[MN_WHEEL_COUNT], mn_chassis_speeds_t *out);

/* What the identifier's decision reads, by reference (no copy of the caller's arrays): the
 * observation after its checks and the consistency figures of this update. */
typedef struct mn__slip_in {
    const mn_real_t *w;        /* measured wheel speeds */
    const mn_real_t *sp;       /* RPM setpoints, NULL when not valid */
    const mn_real_t *cmd;      /* motor commands, NULL when not valid */
    mn_real_t g;               /* gyro rate (read only when gyro_valid) */
    bool gyro_valid;
    mn_real_t dt_s;
    mn_real_t residual;        /* n . w */
    const mn_real_t *omega;    /* triplet rotation rates */
    const mn_real_t *mismatch; /* triplet rotation - gyro */
} mn__slip_in_t;

/* The decision part of mn_slip_verdict_t (same meanings). */
typedef struct mn__slip_out {
    uint8_t candidate_mask;
    uint8_t slip_mask;
    int8_t slip_wheel;
    uint8_t evidence;
    mn_real_t slip_radps;
    mn_real_t pair_discrepancy_radps[2];
    mn_chassis_speeds_t chassis;
} mn__slip_out_t;

/* What mn__slip_id_decide left in v->chassis.vx_mps/vy_mps. */
enum {
    MN__CHASSIS_FULL = 0,   /* the verdict's translation */
    MN__CHASSIS_LS = 1,     /* nothing: the translation is the least-squares one fwd[0..1] . w */
    MN__CHASSIS_LS_PLUS = 2 /* a correction: translation = least squares + v->chassis */
};

/* The identifier after its input checks: fills v. With allow_ls, on a pairwise layout whose pair
 * means give the least-squares translation (pair_ls), the translation is returned relative to the
 * least-squares one, which the caller has cheaper from the counts (MN__CHASSIS_LS or _LS_PLUS);
 * otherwise, or without allow_ls, MN__CHASSIS_FULL. chassis.omega_radps is always set. */
int mn__slip_id_decide(mn_slip_id_t *sid, const mn_kinematics_t *kin, const mn__slip_in_t *in, bool allow_ls,
                       mn__slip_out_t *v);

/* The common case of the pairwise rule, short (odometry, gyro valid): when the layout has
 * pair_ls and pair_tri and neither pair's discrepancy c mismatch_k is over the threshold, no wheel
 * is named, the history ages (as mn__slip_id_decide would do) and true is returned: the verdict is
 * "no slip" with the least-squares translation. Otherwise false and nothing changed. */
bool mn__slip_id_quiet(mn_slip_id_t *sid, const mn_real_t mismatch[MN_WHEEL_COUNT]);

/* The pairwise rule's pieces that the float identifier (slip_id.c) and the fixed-point odometry's
 * slip ticks (odometry_q.c) share. */

/* A pair decision's flag in *evidence: a clear decision (refreshes the pair's history). */
#define MN__STRONG 0x80u

/* The pair's history after an update: a clear decision names `named` for hold_updates updates;
 * otherwise the hold runs down and the name is forgotten when it reaches 0. */
static MN__INLINE void mn__slip_pair_hold(mn_slip_id_t *sid, int p, int named, bool strong)
{
    if (strong) {
        sid->pair_last[p] = (int8_t)named;
        sid->pair_hold[p] = sid->cfg.hold_updates;
    } else if (sid->pair_hold[p] > 0 && --sid->pair_hold[p] == 0) {
        sid->pair_last[p] = -1;
    }
}

/* The history cue alone: pair p's recently named wheel while it is held (MN_SLIP_EV_HISTORY),
 * else none (-1, MN_SLIP_EV_NO_INFO). */
int mn__slip_pair_history(const mn_slip_id_t *sid, int p, uint8_t *evidence);

/* The last cues of a pair decision, after torque and load: with the candidates' tracking errors
 * e[0], e[1] (measured - setpoint, rad/s; NULL without setpoints) the candidate nearer its
 * setpoint, clear when the squared errors differ by more than MN_SLIP_TRACKING_MARGIN times that
 * candidate's squared slip s2[0] or s2[1]; an unclear one gives way to the history; without
 * setpoints the history cue alone. */
int mn__slip_pair_tracking(const mn_slip_id_t *sid, int p, const mn_real_t *e, const mn_real_t s2[2],
                           uint8_t *evidence);

/* All of the values finite? */
bool mn__all_finite(const mn_real_t *v, int n);

/* Comparisons of mn_real_t on their IEEE-754 bits (AVR: integer compares instead of soft-float
 * calls, ~10 instead of ~60 cycles). For non-NaN x, y: mn__key(x) < mn__key(y) <=> x < y
 * (sign-magnitude to two's complement; -0 and +0 both map to 0). mn__abs_key(x) orders |x| and
 * puts inf and NaN above every finite value. */
#if MN_REAL_IS_FLOAT
typedef int32_t mn__key_t;
#define MN__ABS_MASK INT32_C(0x7FFFFFFF)
#else
typedef int64_t mn__key_t;
#define MN__ABS_MASK INT64_C(0x7FFFFFFFFFFFFFFF)
#endif

static inline mn__key_t mn__bits(mn_real_t x)
{
    mn__key_t b;
    memcpy(&b, &x, sizeof b);
    return b;
}

static inline mn__key_t mn__abs_key(mn_real_t x)
{
    return mn__bits(x) & MN__ABS_MASK;
}

static inline mn__key_t mn__key(mn_real_t x)
{
    mn__key_t b = mn__bits(x);
    return b >= 0 ? b : -(b & MN__ABS_MASK);
}

/* |x| > t for finite t >= 0, -0 included (true for NaN and inf x). */
static inline bool mn__abs_gt(mn_real_t x, mn_real_t t)
{
    return mn__abs_key(x) > mn__abs_key(t);
}

/* x < y, x > y for non-NaN x, y. */
static inline bool mn__lt(mn_real_t x, mn_real_t y)
{
    return mn__key(x) < mn__key(y);
}

#endif /* MECANAV_ODOM_COMMON_H */
