/* posctl_q.c - fixed-point twin of the position controller (mecanav/posctl_q.h; the law is that of
 * mecanav/posctl.h, resolutions and ranges in docs/derivations/posctl_q.md). */
#include "mecanav/posctl_q.h"

#include "mecanav/posctl_ref.h"
#include "mn_fixed.h"
#include "mn_math.h"

#define Q16 MN_R(65536.0)
#define COORD_MAX_Q16 ((int32_t)MN_POSCTLQ_COORD_MAX_M * 65536)
#define RADPS_TO_RPM (MN_R(30.0) / MN_PI)
#define CS_NORM_MIN_Q28 INT32_C(263066746) /* 0.98 * 2^28 */
#define CS_NORM_MAX_Q28 INT32_C(273804165) /* 1.02 * 2^28 */

/* ---- integer helpers (the step; the primitives are mn_fixed.h's) --------------------------- */

/* round(v 2^-7) (half up) for v + 64 < 2^31: floor(t / 2^7) of the biased word t = v + 64 + 2^31,
 * written as (t >> 8) << 1 plus bit 7 of t (byte moves and one shift: a 32-bit >> 7 is a 7-round
 * loop on the AVR) */
static MN__INLINE int32_t q23_to_q16(int32_t v)
{
    const uint32_t t = (uint32_t)v + 64u + UINT32_C(0x80000000);
    const uint32_t f = ((t >> 8) << 1) | (uint32_t)((uint8_t)t >> 7);
    return (int32_t)f - INT32_C(0x1000000);
}

/* round(sqrt(n)), bitwise: a round of compare, subtract, shift per result bit, from the highest
 * power of four the byte length of n allows (any power of four at or above the highest one <= n
 * gives the same result: the rounds above it change nothing); 8, 12 or 16 rounds */
static uint32_t isqrt_round(uint32_t n)
{
    uint32_t root = 0, bit = n < (UINT32_C(1) << 16) ? UINT32_C(1) << 14
                           : (n < (UINT32_C(1) << 24) ? UINT32_C(1) << 22 : UINT32_C(1) << 30);
    do {
        const uint32_t trial = root + bit;
        root >>= 1;
        if (n >= trial) {
            n -= trial;
            root += bit;
        }
        bit >>= 2;
    } while (bit != 0);
    return n > root ? root + 1 : root; /* n is now N - root^2; N > root^2 + root: nearer root + 1 */
}

/* min(vmax, sqrt(2 a x - (a / k)^2)) for lin < x < cruise (2^-16), in 2^-12 */
static int16_t profile_root_q12(const mn_posctlq_profile_t *p, uint32_t ax)
{
    /* 2 a |x| (2^-12 x 2^-12 = 2^-24) < vmax^2 + (a / k)^2 < 240: below 2^32 */
    const uint32_t prod = p->two_a_q12 * ((ax + 8u) >> 4);
    const uint32_t v2 = prod > p->sq_off_q24 ? prod - p->sq_off_q24 : 0;
    return v2 >= p->vmax2_q24 ? p->vmax_q12 : (int16_t)isqrt_round(v2);
}

/* sign(x) min(vmax, P(|x|)) (mecanav/posctl.h), x in 2^-16, speed in 2^-12 (|v| < 8: 16 bits);
 * the square root only on the braking ramp below vmax. */
static int16_t profile_q12(const mn_posctlq_profile_t *p, int32_t x)
{
    const uint32_t ax = mn__uabs32(x);
    int16_t v;
    if (ax >= (uint32_t)p->cruise_q16) {
        v = p->vmax_q12;
    } else if (ax <= (uint32_t)p->lin_q16) {
        /* k |x| < vmax < 8 here (x < cruise), so |x| < 256 (k >= 1/32): x 2^-16 k 2^-10 4 2^-16 */
        const int32_t kx = mn__mul_shr16_round((int32_t)ax * 4, p->k_q10);
        v = kx > p->vmax_q12 ? p->vmax_q12 : (int16_t)kx;
    } else {
        v = profile_root_q12(p, ax);
    }
    return x < 0 ? (int16_t)-v : v;
}

/* |e| (binary angle, <= 2^31) in 2^-16 rad: |e| 2 pi 2^-16 = (|e| 2^-12) (pi 2^13) 2^-16; the
 * >> 12 as a word move, << 4 and a nibble (a 32-bit >> 12 would be a 12-round loop) */
#define PI_Q13 INT16_C(25736) /* pi 2^13 = 25735.93 */
static int32_t bam_to_q16rad(uint32_t ae)
{
    const uint32_t e20 = ((uint32_t)mn__hi16u_floor(ae) << 4) | (uint8_t)((uint8_t)((uint16_t)ae >> 8) >> 4);
    return mn__mul_shr16_round((int32_t)e20, PI_Q13);
}

/* ---- conversions at init, set_config, set_path (float) ------------------------------------ */

/* round(v) for v >= 0, saturated at INT32_MAX */
static int32_t round_sat_i32(mn_real_t v)
{
    return v + MN_R(0.5) >= MN_R(2147483647.0) ? INT32_MAX : (int32_t)(v + MN_R(0.5));
}

static uint32_t round_sat_u32(mn_real_t v)
{
    return v + MN_R(0.5) >= MN_R(4294967295.0) ? UINT32_MAX : (uint32_t)(v + MN_R(0.5));
}

static mn_status_t profile_from(mn_real_t vmax, mn_real_t a, mn_real_t k, mn_real_t vmax_lim, mn_posctlq_profile_t *p)
{
    if (!(vmax <= vmax_lim && vmax * MN_R(4096.0) + MN_R(0.5) < MN_R(32768.0)) || !(a < MN_R(524288.0)) || !(k >= MN_R(0.03125)) || !(k * 1024 + MN_R(0.5) < MN_R(32768.0))) {
        return MN_ERR_RANGE;
    }
    const mn_real_t va = a / k; /* where the pieces meet (posctl.c: cruise_from) */
    if (vmax > va && !(vmax * vmax + va * va < 240)) {
        return MN_ERR_RANGE;
    }
    const mn_real_t cruise = vmax <= va ? vmax / k : (vmax * vmax + va * va) / (2 * a);
    p->vmax_q12 = (int16_t)mn__round_i32(vmax * MN_R(4096.0));
    p->cruise_q16 = round_sat_i32(cruise * Q16);
    p->lin_q16 = round_sat_i32(va / k * Q16);
    p->two_a_q12 = round_sat_u32(2 * a * MN_R(4096.0));
    p->sq_off_q24 = round_sat_u32(va * va * MN_R(16777216.0));
    p->vmax2_q24 = (uint32_t)mn__round_i32(vmax * vmax * MN_R(16777216.0));
    p->k_q10 = (int16_t)mn__round_i32(k * 1024);
    return MN_OK;
}

/* What the step needs from cfg and dt, without touching q. */
typedef struct {
    mn_posctlq_profile_t along, heading;
    int16_t k_cross_q10;
    int32_t cross_max_q16m, pos_tol_q16m, dv_max_q16mps, dw_max_q16radps, wheel_max_q23radps;
    uint32_t pos_tol2_q32, heading_tol_bam, vmax2_lim_q24, dv_max2_q32, vclamp_v2max_q24;
    uint16_t vclamp_inv;
    uint8_t vclamp_shift;
    uint32_t head_cruise_bam, head_lin_bam;
    int16_t k_heading_bam;
} cfg_q_t;

/* gain: |kin->inv[.][c]| (rad/s per m/s, per rad/s) */
static mn_status_t cfg_to_q(const mn_posctl_config_t *cfg, mn_real_t dt_s, const mn_real_t gain[3], cfg_q_t *cq)
{
    mn_status_t st = mn_posctl_check_config(cfg);
    if (st != MN_OK) {
        return st;
    }
    st = profile_from(cfg->vmax_mps, cfg->amax_mps2, cfg->k_pos_per_s, 4, &cq->along);
    if (st == MN_OK) {
        st = profile_from(cfg->omega_max_radps, cfg->alpha_max_radps2, cfg->k_heading_per_s, 8, &cq->heading);
    }
    if (st != MN_OK) {
        return st;
    }
    const mn_real_t dv = cfg->amax_mps2 * dt_s * Q16, dw = cfg->alpha_max_radps2 * dt_s * Q16;
    const mn_real_t kc = cfg->k_cross_per_s;
    if (!(dv >= 1 && dv + MN_R(0.5) < MN_R(16384.0)) || !(dw >= 1 && dw < MN_R(4194304.0)) ||
        !(kc >= MN_R(0.03125) && kc * 1024 + MN_R(0.5) < MN_R(32768.0)) ||
        !(cfg->pos_tol_m * Q16 + MN_R(0.5) < MN_R(32768.0)) || !(cfg->heading_tol_rad < MN_PI) ||
        !(cfg->wheel_max_radps < 200)) {
        return MN_ERR_RANGE;
    }
    /* wheel speeds (2^-23 rad/s) of commands up to twice the limits stay below 2^31 */
    if (!(2 * cfg->vmax_mps * (gain[0] + gain[1]) + 2 * cfg->omega_max_radps * gain[2] < 250)) {
        return MN_ERR_RANGE;
    }
    cq->k_cross_q10 = (int16_t)mn__round_i32(kc * 1024);
    /* heading profile thresholds in binary angle (beyond pi: never reached), gain k 2 pi 2^6 */
    {
        const mn_real_t kh = cfg->k_heading_per_s, a = cfg->alpha_max_radps2, om = cfg->omega_max_radps;
        const mn_real_t wa = a / kh;
        const mn_real_t cruise = om <= wa ? om / kh : (om * om + wa * wa) / (2 * a);
        const mn_real_t per_rad = MN_R(4294967296.0) / (2 * MN_PI);
        cq->head_cruise_bam = round_sat_u32(cruise * per_rad);
        cq->head_lin_bam = round_sat_u32(wa / kh * per_rad);
        cq->k_heading_bam = (int16_t)mn__round_i32(kh * 2 * MN_PI * 64); /* k < 32: < 12868 */
    }
    const mn_real_t cmax = MN_R(4096.0) / kc; /* k_cross |c| <= 4096 m/s and |c| < 2^25 (velocity_target: c 4 < 2^29 into mul_s16) */
    cq->cross_max_q16m = mn__round_i32((cmax < MN_R(500.0) ? cmax : MN_R(500.0)) * Q16);
    cq->pos_tol_q16m = mn__round_i32(cfg->pos_tol_m * Q16);
    cq->pos_tol2_q32 = (uint32_t)cq->pos_tol_q16m * (uint32_t)cq->pos_tol_q16m;
    cq->heading_tol_bam = mn_q_bam_from_rad(cfg->heading_tol_rad);
    const uint32_t vmax_q12 = (uint32_t)cq->along.vmax_q12;
    cq->vmax2_lim_q24 = cq->along.vmax2_q24 + 2 * vmax_q12 + 1; /* (vmax + 2^-12)^2 */
    {
        const uint32_t v2 = cq->along.vmax2_q24;
        uint8_t t = 0;
        while ((v2 >> t) >= (UINT32_C(1) << 15)) {
            t++;
        }
        const uint32_t vs = v2 >> t;
        cq->vclamp_shift = vs >= (UINT32_C(1) << 14) ? t : 0xFFu; /* vmax < 0.011 m/s: exact path */
        cq->vclamp_inv = cq->vclamp_shift != 0xFFu ? (uint16_t)(((UINT32_C(1) << 28) + vs - 1u) / vs) : 0u;
        cq->vclamp_v2max_q24 = v2 + v2 / 4u;
    }
    cq->dv_max_q16mps = mn__round_i32(dv);
    cq->dv_max2_q32 = (uint32_t)cq->dv_max_q16mps * (uint32_t)cq->dv_max_q16mps;
    cq->dw_max_q16radps = mn__round_i32(dw);
    cq->wheel_max_q23radps = mn__round_i32(cfg->wheel_max_radps * MN_R(8388608.0));
    return MN_OK;
}

static void cfg_store(mn_posctlq_t *q, const cfg_q_t *cq)
{
    q->along = cq->along;
    q->heading = cq->heading;
    q->k_cross_q10 = cq->k_cross_q10;
    q->cross_max_q16m = cq->cross_max_q16m;
    q->pos_tol_q16m = cq->pos_tol_q16m;
    q->pos_tol2_q32 = cq->pos_tol2_q32;
    q->heading_tol_bam = cq->heading_tol_bam;
    q->head_cruise_bam = cq->head_cruise_bam;
    q->head_lin_bam = cq->head_lin_bam;
    q->k_heading_bam = cq->k_heading_bam;
    q->vmax2_lim_q24 = cq->vmax2_lim_q24;
    q->vclamp_v2max_q24 = cq->vclamp_v2max_q24;
    q->vclamp_inv = cq->vclamp_inv;
    q->vclamp_shift = cq->vclamp_shift;
    q->dv_max_q16mps = cq->dv_max_q16mps;
    q->dv_max2_q32 = cq->dv_max2_q32;
    q->dw_max_q16radps = cq->dw_max_q16radps;
    q->wheel_max_q23radps = cq->wheel_max_q23radps;
}

/* The embedded float path (set by mn_posctl_set_path / re-derived by mn_posctl_set_config) in
 * integers. Unit vectors are rounded to Q14 and then shortened by one LSB on the larger
 * component until |u|^2 <= 1, so that vmax along u never exceeds vmax by rounding. */
static void path_to_q(mn_posctlq_t *q)
{
    const mn_posctl_t *pc = &q->pc;
    q->start_x_q16m = mn__round_i32(pc->start.x_m * Q16);
    q->start_y_q16m = mn__round_i32(pc->start.y_m * Q16);
    for (uint8_t i = 0; i < MN_POSCTL_MAX_WAYPOINTS; ++i) {
        q->wp_x_q16m[i] = mn__round_i32(pc->wp[i].x_m * Q16);
        q->wp_y_q16m[i] = mn__round_i32(pc->wp[i].y_m * Q16);
        q->wp_theta_bam[i] = mn_q_bam_from_rad(pc->wp[i].theta_rad);
        int32_t ux = mn__round_i32(pc->seg_ux[i] * MN_R(16384.0));
        int32_t uy = mn__round_i32(pc->seg_uy[i] * MN_R(16384.0));
        while (ux * ux + uy * uy > (INT32_C(1) << 28)) {
            if ((ux < 0 ? -ux : ux) >= (uy < 0 ? -uy : uy)) {
                ux += ux < 0 ? 1 : -1;
            } else {
                uy += uy < 0 ? 1 : -1;
            }
        }
        q->seg_ux_q14[i] = (int16_t)ux;
        q->seg_uy_q14[i] = (int16_t)uy;
        q->seg_len_q16m[i] = mn__round_i32(pc->seg_len_m[i] * Q16);
        q->to_stop_q16m[i] = mn__round_i32(pc->to_stop_m[i] * Q16);
        q->is_stop[i] = (uint8_t)((pc->stop_mask >> i) & 1u);
    }
}

/* ---- public API --------------------------------------------------------------------------- */

mn_status_t mn_posctlq_init(mn_posctlq_t *q, const mn_posctl_config_t *cfg, const mn_kinematics_t *kin,
                            mn_real_t dt_s)
{
    if (q == NULL || kin == NULL || cfg == NULL) {
        return MN_ERR_NULL;
    }
    if (!mn_is_finite(dt_s)) {
        return MN_ERR_NONFINITE;
    }
    if (!(dt_s > 0)) {
        return MN_ERR_RANGE;
    }
    mn_status_t st = mn_posctl_check_config(cfg);
    if (st != MN_OK) {
        return st;
    }
    /* mecanum-type layout: one magnitude per column of inv; vx, vy gains < 16 (Q11), omega < 8 (Q12) */
    if (kin->inv_shared != 7u) {
        return MN_ERR_RANGE;
    }
    mn_real_t g[3];
    int16_t gain[3];
    for (int c = 0; c < 3; ++c) {
        g[c] = kin->inv_abs[c];
        const mn_real_t gq = g[c] * (c < 2 ? MN_R(2048.0) : MN_R(4096.0));
        if (!mn_is_finite(gq) || !(gq >= 0 && gq + MN_R(0.5) < MN_R(32768.0))) {
            return MN_ERR_RANGE;
        }
        gain[c] = (int16_t)mn__round_i32(gq);
    }
    cfg_q_t cq;
    st = cfg_to_q(cfg, dt_s, g, &cq);
    if (st != MN_OK) {
        return st;
    }
    st = mn_posctl_init(&q->pc, cfg, kin);
    if (st != MN_OK) {
        return st;
    }
    q->dt_s = dt_s;
    cfg_store(q, &cq);
    for (int c = 0; c < 3; ++c) {
        q->inv_gain[c] = gain[c];
        q->inv_abs[c] = g[c];
    }
    for (int i = 0; i < MN_WHEEL_COUNT; ++i) {
        /* wheel i = s0 g0 vx + s1 g1 vy + s2 g2 w = s0 (g0 vx + s0 s1 g1 vy) + s2 g2 w */
        const unsigned s0 = (kin->inv_neg[0] >> i) & 1u, s1 = (kin->inv_neg[1] >> i) & 1u;
        const unsigned s2 = (kin->inv_neg[2] >> i) & 1u;
        q->wheel_sel[i] = (uint8_t)(s0 | ((s0 ^ s1) << 1) | (s2 << 2));
    }
    path_to_q(q);
    q->vfx_q16mps = q->vfy_q16mps = q->omega_q16radps = 0;
    return MN_OK;
}

mn_status_t mn_posctlq_set_config(mn_posctlq_t *q, const mn_posctl_config_t *cfg)
{
    if (q == NULL || cfg == NULL) {
        return MN_ERR_NULL;
    }
    cfg_q_t cq;
    mn_status_t st = cfg_to_q(cfg, q->dt_s, q->inv_abs, &cq);
    if (st != MN_OK) {
        return st;
    }
    st = mn_posctl_set_config(&q->pc, cfg);
    if (st != MN_OK) {
        return st;
    }
    cfg_store(q, &cq);
    path_to_q(q); /* stop points and to_stop follow corner_max_rad */
    return MN_OK;
}

static int coord_ok(const mn_pose2d_t *p)
{
    const mn_real_t lim = (mn_real_t)MN_POSCTLQ_COORD_MAX_M;
    return mn_fabs(p->x_m) < lim && mn_fabs(p->y_m) < lim;
}

mn_status_t mn_posctlq_set_path(mn_posctlq_t *q, const mn_pose2d_t *current, const mn_pose2d_t *waypoints,
                                uint8_t count)
{
    if (q == NULL) {
        return MN_ERR_NULL;
    }
    /* the float controller's checks first (same errors), then the formats' ranges */
    const mn_status_t chk = mn_posctl_check_path(current, waypoints, count);
    if (chk != MN_OK) {
        return chk;
    }
    if (!coord_ok(current)) {
        return MN_ERR_RANGE;
    }
    mn_real_t total = 0;
    for (uint8_t i = 0; i < count; ++i) {
        if (!coord_ok(&waypoints[i])) {
            return MN_ERR_RANGE;
        }
        const mn_pose2d_t *a = i == 0 ? current : &waypoints[i - 1];
        const mn_real_t dx = waypoints[i].x_m - a->x_m, dy = waypoints[i].y_m - a->y_m;
        total += mn_sqrt(dx * dx + dy * dy);
    }
    if (!(total <= (mn_real_t)MN_POSCTLQ_PATH_MAX_M)) {
        return MN_ERR_RANGE;
    }
    const mn_status_t st = mn_posctl_set_path(&q->pc, current, waypoints, count);
    if (st != MN_OK) {
        return st;
    }
    path_to_q(q);
    return MN_OK;
}

mn_status_t mn_posctlq_stop(mn_posctlq_t *q)
{
    if (q == NULL) {
        return MN_ERR_NULL;
    }
    mn_posctl_stop(&q->pc);
    q->vfx_q16mps = q->vfy_q16mps = q->omega_q16radps = 0;
    return MN_OK;
}

/* The step is split into small functions. Segment errors and wheels are kept out of line
 * (MN__NOINLINE): inlined, the one large function has ~20 live 32-bit values and spills them to a
 * frame beyond the 64 bytes that ldd/std reach directly (measured: +240 and +120 cycles); the
 * others are inlined by the compiler (measured: -340 cycles against calling each, whose
 * prologue and epilogue save and restore up to 18 registers). */

typedef struct {
    int32_t s, c, d, pt; /* along, cross, to the stop point, (p - B).t */
    int32_t e;           /* heading error, signed binary angle */
} seg_err_q_t;

/* Errors against segment i; taken from B, so that they are exact at the waypoint whatever the
 * rounding of the unit vector: (p - B).t = s - |AB|, d = -(p - B).t + to_stop. */
static MN__NOINLINE void segment_errors(const mn_posctlq_t *q, uint8_t i, const mn_qpose_t *p, seg_err_q_t *se)
{
    const int16_t ux = q->seg_ux_q14[i], uy = q->seg_uy_q14[i];
    const int32_t rx = p->x_q16m - q->wp_x_q16m[i], ry = p->y_q16m - q->wp_y_q16m[i];
    const int32_t pt = mn__mul_q14_round(rx, ux) + mn__mul_q14_round(ry, uy);
    se->pt = pt;
    se->c = mn__mul_q14_round(ry, ux) - mn__mul_q14_round(rx, uy);
    se->s = q->seg_len_q16m[i] + pt;
    se->d = q->to_stop_q16m[i] - pt;
    const uint32_t de = q->wp_theta_bam[i] - p->theta_bam; /* wraps: [-pi, pi) as signed */
    se->e = mn__s32_from_bits(de);
}

/* Stop point i reached: within pos_tol (|d|, |c| first, then d^2 + c^2) and heading_tol. */
static bool reached(const mn_posctlq_t *q, const seg_err_q_t *se)
{
    const int32_t tol = q->pos_tol_q16m; /* < 2^15: 16 x 16 squares */
    if (se->d > tol || se->d < -tol || se->c > tol || se->c < -tol) {
        return false;
    }
    const int16_t d = (int16_t)se->d, c = (int16_t)se->c;
    return (uint32_t)mn__mul_ss(d, d) + (uint32_t)mn__mul_ss(c, c) <= q->pos_tol2_q32 &&
           mn__uabs32(se->e) <= q->heading_tol_bam;
}

/* Field-frame velocity target in 2^-12 m/s (16 bits: |v| < 8 m/s), |v| <= vmax. */
static void velocity_target(const mn_posctlq_t *q, int16_t ux, int16_t uy, int32_t d, int32_t c,
                                        int16_t tv[2])
{
    int16_t vt = profile_q12(&q->along, d);
    int32_t vn32 = -mn__mul_shr16_round(c * 4, q->k_cross_q10); /* |c| <= 500 m: c 4 < 2^29 */
    const int16_t vmax = q->along.vmax_q12;
    bool force = false;
    if (vn32 > 16383 || vn32 < -16383) {
        /* far off the path: |v| > vmax for sure; scale (vt, vn) alike until vn fits (the
         * limit below keeps only the direction) */
        int32_t vt32 = vt;
        while (vn32 > 16383 || vn32 < -16383) {
            vn32 /= 2;
            vt32 /= 2;
        }
        vt = (int16_t)vt32;
        force = true;
    }
    const int16_t vn = (int16_t)vn32;
    /* rotated by u (|u| <= 1): |.| <= |(vt, vn)| 2^14 < 2^28.5, times 4 < 2^31 */
    int16_t tvx = mn__hi16_round((mn__mul_ss(vt, ux) - mn__mul_ss(vn, uy)) * 4);
    int16_t tvy = mn__hi16_round((mn__mul_ss(vt, uy) + mn__mul_ss(vn, ux)) * 4);
    const uint16_t atx = (uint16_t)(tvx < 0 ? -tvx : tvx), aty = (uint16_t)(tvy < 0 ? -tvy : tvy);
    if (force || (uint16_t)(atx + aty) > (uint16_t)vmax) {
        const uint32_t v2 = (uint32_t)mn__mul_ss((int16_t)atx, (int16_t)atx) + (uint32_t)mn__mul_ss((int16_t)aty, (int16_t)aty);
        if (force || v2 > q->vmax2_lim_q24) {
            /* f = vmax / |v| in Q14 (<= 2^15 when forced: |v| >= 2 m/s there) */
            uint32_t f;
            if (!force && q->vclamp_shift != 0xFFu && v2 <= q->vclamp_v2max_q24) {
                /* just over vmax (cruise with a cross-track correction): f = 1 / sqrt(y),
                 * y = v^2 / vmax^2 in [1, 1.25] (Q14, rounded down by at most 2^-14), by two
                 * Newton steps from f = 1. Every Newton iterate of 1/sqrt after the first lies
                 * at or below the root, so |v| ends at or below vmax; relative error after two
                 * steps <= 1.5 (1.5 e^2)^2, e = sqrt(y) - 1 <= 0.118: 7e-4 (no division, no
                 * square root: ~250 cycles on the AVR against ~1,000) */
                /* the >> 14 and >> 15 below as high words of products scaled by 4 and 2 (no
                 * shift loops; every product scaled stays below 2^32, bounds in the comments) */
                /* v2 >> shift (< 40960): whole bytes first (moves), then under 8 rounds */
                uint32_t v2s = v2;
                uint8_t sh = q->vclamp_shift;
                if (sh >= 16u) {
                    v2s = mn__hi16u_floor(v2s);
                    sh = (uint8_t)(sh - 16u);
                }
                if (sh >= 8u) {
                    v2s >>= 8;
                    sh = (uint8_t)(sh - 8u);
                }
                const uint16_t vs = (uint16_t)(v2s >> sh);
                const uint16_t y = mn__hi16u_floor((uint32_t)vs * q->vclamp_inv * 4u);          /* < 2^30 x 4 */
                uint16_t g = 16384u;
                for (uint8_t it = 0; it < 2; ++it) {
                    const uint16_t gg = mn__hi16u_floor((uint32_t)g * g * 4u);                    /* <= 2^28 x 4 */
                    const uint16_t t = mn__hi16u_floor((uint32_t)gg * y * 4u);                    /* < 2^29 x 4 */
                    g = mn__hi16u_floor((uint32_t)g * (uint16_t)(49152u - t) * 2u);               /* < 2^30 x 2 */
                }
                f = g;
            } else {
                f = ((uint32_t)(uint16_t)vmax << 14) / isqrt_round(v2);
            }
            tvx = mn__shr_to16_floor(mn__mul_us((uint16_t)f, tvx), 14); /* f <= 2^15: a 16 x 16 product */
            tvy = mn__shr_to16_floor(mn__mul_us((uint16_t)f, tvy), 14);
        }
    }
    tv[0] = tvx;
    tv[1] = tvy;
}

/* New command vf (2^-16 m/s, in: the last one) towards tv (2^-12): |dv| <= amax dt as a vector,
 * the cross-track part of the change first. */
static void accel_limit(const mn_posctlq_t *q, int16_t ux, int16_t uy, const int16_t tv[2],
                                    int32_t vf[2])
{
    int32_t dvx = (int32_t)tv[0] * 16 - vf[0], dvy = (int32_t)tv[1] * 16 - vf[1];
    const int32_t dv_max = q->dv_max_q16mps;
    const uint32_t adx = mn__uabs32(dvx), ady = mn__uabs32(dvy);
    if (adx + ady > (uint32_t)dv_max &&
        (adx > (uint32_t)dv_max || ady > (uint32_t)dv_max ||
         (uint32_t)mn__mul_ss((int16_t)adx, (int16_t)adx) + (uint32_t)mn__mul_ss((int16_t)ady, (int16_t)ady) > q->dv_max2_q32)) {
        int32_t dn = mn__mul_q14_round(dvy, ux) - mn__mul_q14_round(dvx, uy);
        int32_t dtl = mn__mul_q14_round(dvx, ux) + mn__mul_q14_round(dvy, uy);
        if (dn > dv_max) {
            dn = dv_max;
            dtl = 0;
        } else if (dn < -dv_max) {
            dn = -dv_max;
            dtl = 0;
        } else {
            /* budget = round(sqrt(dv_max^2 - dn^2)); it is dv_max itself while dn^2 < dv_max
             * (floor root dv_max - 1, remainder 2 dv_max - 1 - dn^2 > dv_max - 1), as on a
             * straight segment: the root only for a real cross-track change */
            const int16_t dn16 = (int16_t)dn;
            const uint32_t dn2 = (uint32_t)mn__mul_ss(dn16, dn16);
            const int32_t budget =
                dn2 < (uint32_t)dv_max ? dv_max : (int32_t)isqrt_round(q->dv_max2_q32 - dn2);
            if (dtl > budget) {
                dtl = budget;
            } else if (dtl < -budget) {
                dtl = -budget;
            }
        }
        /* |dtl|, |dn| <= dv_max < 2^14: 16 x 16 products, |.| <= dv_max 2^14 < 2^28 */
        const int16_t dt16 = (int16_t)dtl, dn16 = (int16_t)dn;
        dvx = mn__hi16_round((mn__mul_ss(dt16, ux) - mn__mul_ss(dn16, uy)) * 4);
        dvy = mn__hi16_round((mn__mul_ss(dt16, uy) + mn__mul_ss(dn16, ux)) * 4);
    }
    vf[0] += dvx;
    vf[1] += dvy;
}

/* New rate command (2^-16 rad/s): heading profile on e, |dw| <= alpha_max dt. The cruise and
 * linear pieces are taken on the binary angle itself (thresholds and gain converted at
 * set_config): |e| >> 10 (2^22 per turn) times k 2 pi 2^6 2^-16 is k |e| in 2^-12 rad/s; only
 * the square-root piece converts e to 2^-16 rad. */
static int32_t rate_command(const mn_posctlq_t *q, int32_t e)
{
    const uint32_t ae = mn__uabs32(e);
    const mn_posctlq_profile_t *p = &q->heading;
    int16_t v;
    if (ae >= q->head_cruise_bam) {
        v = p->vmax_q12;
    } else if (ae <= q->head_lin_bam) {
        /* (ae >> 10) as its two 16-bit halves, from 16-bit shifts (no 10-round loop) */
        const uint16_t ah = mn__hi16u_floor(ae), al = (uint16_t)ae;
        const int32_t kx = mn__mul_halves_shr16_round((int16_t)(ah >> 10), (uint16_t)((uint16_t)(ah << 6) | (al >> 10)),
                                                      q->k_heading_bam);
        v = kx > p->vmax_q12 ? p->vmax_q12 : (int16_t)kx;
    } else {
        v = profile_root_q12(p, (uint32_t)bam_to_q16rad(ae));
    }
    const int32_t tw = (int32_t)(e < 0 ? (int16_t)-v : v) * 16;
    int32_t dw = tw - q->omega_q16radps;
    if (dw > q->dw_max_q16radps) {
        dw = q->dw_max_q16radps;
    } else if (dw < -q->dw_max_q16radps) {
        dw = -q->dw_max_q16radps;
    }
    return q->omega_q16radps + dw;
}

/* Robot-frame command (2^-12 m/s, 2^-11 rad/s) -> wheels in 2^-23 rad/s, one product per column
 * (mecanum rows are +-gain). Returns the index of the fastest wheel, its |speed| in *peak. */
static MN__NOINLINE uint8_t wheels_q23(const mn_posctlq_t *q, int16_t vx12, int16_t vy12, int16_t w11,
                                      int32_t wh[MN_WHEEL_COUNT], uint32_t *peak)
{
    const int32_t c0 = mn__mul_ss(vx12, q->inv_gain[0]);
    const int32_t c1 = mn__mul_ss(vy12, q->inv_gain[1]);
    const int32_t c2 = mn__mul_ss(w11, q->inv_gain[2]);
    const int32_t pp = c0 + c1, pm = c0 - c1; /* +-vx +-vy is one of +-pp, +-pm */
    uint32_t pk = 0;
    uint8_t pi = 0;
    for (uint8_t i = 0; i < MN_WHEEL_COUNT; ++i) {
        const uint8_t f = q->wheel_sel[i];
        int32_t sum = (f & 2u) ? pm : pp;
        if (f & 1u) {
            sum = -sum;
        }
        sum = (f & 4u) ? sum - c2 : sum + c2;
        wh[i] = sum;
        const uint32_t a = mn__uabs32(sum);
        if (a > pk) {
            pk = a;
            pi = i;
        }
    }
    *peak = pk;
    return pi;
}

/* The output of the idle controller. */
static MN__NOINLINE void idle_output(const mn_posctlq_t *q, mn_posctlq_output_t *out)
{
    for (int w = 0; w < MN_WHEEL_COUNT; ++w) {
        out->wheel_q16radps[w] = 0;
    }
    out->vx_q16mps = out->vy_q16mps = out->omega_q16radps = 0;
    out->along_q16m = out->cross_q16m = out->dist_to_stop_q16m = out->heading_err_bam = 0;
    out->target_index = q->pc.index;
    out->mode = MN_POSCTL_IDLE;
    out->arrived = false;
    out->desaturated = false;
}

mn_status_t mn_posctlq_step(mn_posctlq_t *q, const mn_qpose_t *pose, mn_posctlq_output_t *out)
{
    if (q == NULL || pose == NULL || out == NULL) {
        return MN_ERR_NULL;
    }
    if (pose->x_q16m >= COORD_MAX_Q16 || pose->x_q16m <= -COORD_MAX_Q16 || pose->y_q16m >= COORD_MAX_Q16 ||
        pose->y_q16m <= -COORD_MAX_Q16) {
        return MN_ERR_RANGE;
    }
    const int16_t ct = pose->cos_q14, st = pose->sin_q14;
    const int32_t n2 = mn__mul_ss(ct, ct) + mn__mul_ss(st, st);
    if (n2 < CS_NORM_MIN_Q28 || n2 > CS_NORM_MAX_Q28) {
        return MN_ERR_RANGE; /* not a (cos, sin) pair */
    }
    if (q->pc.mode == MN_POSCTL_IDLE) {
        idle_output(q, out);
        return MN_OK;
    }

    /* Waypoint advance on locals (nothing is stored unless the whole step succeeds). */
    uint8_t idx = q->pc.index;
    uint8_t mode = q->pc.mode;
    seg_err_q_t se;
    for (;;) {
        segment_errors(q, idx, pose, &se);
        if (mode != MN_POSCTL_RUNNING) {
            break;
        }
        if (q->is_stop[idx]) {
            if (!reached(q, &se)) {
                break;
            }
            if (idx + 1 == q->pc.count) {
                mode = MN_POSCTL_ARRIVED; /* latched; keep holding this pose */
                break;
            }
            idx++;
        } else if (se.pt >= 0) {
            idx++; /* pass-through waypoint (never the last one: that is a stop point) */
        } else {
            break;
        }
    }
    if (mn__uabs32(se.c) > (uint32_t)q->cross_max_q16m) {
        return MN_ERR_RANGE;
    }

    const int16_t ux = q->seg_ux_q14[idx], uy = q->seg_uy_q14[idx];
    int16_t tv[2];
    velocity_target(q, ux, uy, se.d, se.c, tv);
    int32_t vf[2] = {q->vfx_q16mps, q->vfy_q16mps};
    accel_limit(q, ux, uy, tv, vf);
    int32_t w = rate_command(q, se.e);

    /* Field -> robot frame in 2^-12 m/s: |f| <= 2^14 - 1 (4 m/s), each rotated sum < 2^28.5,
     * times 4 < 2^31; >> 16 is a word move. */
    const int16_t fx12 = mn__shr_to16_round_sat(vf[0], 4, 16383), fy12 = mn__shr_to16_round_sat(vf[1], 4, 16383);
    const int16_t vx12 = mn__hi16_round((mn__mul_ss(fx12, ct) + mn__mul_ss(fy12, st)) * 4);
    const int16_t vy12 = mn__hi16_round((mn__mul_ss(fy12, ct) - mn__mul_ss(fx12, st)) * 4);
    int32_t wh[MN_WHEEL_COUNT];
    uint32_t peak;
    const uint8_t peak_i = wheels_q23(q, vx12, vy12, mn__shr_to16_round_sat(w, 5, 32767), wh, &peak);
    int32_t vx = (int32_t)vx12 * 16, vy = (int32_t)vy12 * 16;
    bool desat = false;
    const int32_t wmax = q->wheel_max_q23radps;
    if (peak > (uint32_t)wmax) {
        /* f = wmax / peak in Q15, rounded down: both halved until peak < 2^15 (ratio kept to
         * 2^-14), the denominator + 1 so that no wheel ends above wmax */
        uint32_t num = (uint32_t)wmax, den = peak;
        while (den > 32767u) {
            num >>= 1;
            den >>= 1;
        }
        const int16_t f = (int16_t)((num << 15) / (den + 1u));
        for (uint8_t i = 0; i < MN_WHEEL_COUNT; ++i) {
            const int32_t v = mn__mul_q15_round(wh[i], f);
            wh[i] = v > wmax ? wmax : (v < -wmax ? -wmax : v);
        }
        wh[peak_i] = wh[peak_i] < 0 ? -wmax : wmax;
        vf[0] = mn__mul_q15_round(vf[0], f);
        vf[1] = mn__mul_q15_round(vf[1], f);
        w = mn__mul_q15_round(w, f);
        vx = mn__mul_q15_round(vx, f);
        vy = mn__mul_q15_round(vy, f);
        desat = true;
    }

    /* Success from here on. */
    q->vfx_q16mps = vf[0];
    q->vfy_q16mps = vf[1];
    q->omega_q16radps = w;
    q->pc.index = idx;
    q->pc.mode = mode;

    for (uint8_t i = 0; i < MN_WHEEL_COUNT; ++i) {
        out->wheel_q16radps[i] = q23_to_q16(wh[i]);
    }
    out->vx_q16mps = vx;
    out->vy_q16mps = vy;
    out->omega_q16radps = w;
    out->along_q16m = se.s;
    out->cross_q16m = se.c;
    out->dist_to_stop_q16m = se.d;
    out->heading_err_bam = se.e;
    out->target_index = idx;
    out->mode = mode;
    out->arrived = (mode == MN_POSCTL_ARRIVED);
    out->desaturated = desat;
    return MN_OK;
}

mn_status_t mn_posctlq_output_to_float(const mn_posctlq_t *q, const mn_posctlq_output_t *out,
                                       mn_posctl_output_t *f)
{
    if (q == NULL || out == NULL || f == NULL) {
        return MN_ERR_NULL;
    }
    f->chassis.vx_mps = mn_q_to_real(out->vx_q16mps, 16);
    f->chassis.vy_mps = mn_q_to_real(out->vy_q16mps, 16);
    f->chassis.omega_radps = mn_q_to_real(out->omega_q16radps, 16);
    for (int i = 0; i < MN_WHEEL_COUNT; ++i) {
        f->wheels.w_radps[i] = mn_q_to_real(out->wheel_q16radps[i], 16);
        f->wheel_rpm[i] = f->wheels.w_radps[i] * RADPS_TO_RPM;
    }
    f->along_m = mn_q_to_real(out->along_q16m, 16);
    f->cross_m = mn_q_to_real(out->cross_q16m, 16);
    f->dist_to_stop_m = mn_q_to_real(out->dist_to_stop_q16m, 16);
    f->heading_err_rad = mn_q_rad_from_bam((uint32_t)out->heading_err_bam);
    f->target_index = out->target_index;
    f->mode = out->mode;
    f->arrived = out->arrived;
    f->desaturated = out->desaturated;
    return MN_OK;
}

mn_status_t mn_posctlq_reference(const mn_posctlq_t *q, const mn_posctlq_output_t *out, mn_pose2d_t *ref)
{
    if (q == NULL || out == NULL || ref == NULL) {
        return MN_ERR_NULL;
    }
    mn_posctl_output_t f;
    const mn_status_t st = mn_posctlq_output_to_float(q, out, &f);
    if (st != MN_OK) {
        return st;
    }
    return mn_posctl_reference(&q->pc, &f, ref);
}
