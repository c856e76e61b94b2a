/*
 * calibration.c - least-squares fit of the paper's experimental R (see mecanav/calibration.h).
 *
 * Regression through the origin y = k g (y = wheel rotation, g = gyro rotation), accumulated in
 * the running form (the analogue of Welford's variance update):
 *   S' = S + g^2,  k' = k + g (y - k g) / S',  SSE' = SSE + (y - k g)(y - k' g)
 * which gives exactly k = sum(g y) / sum(g^2) and SSE = sum((y - k g)^2) without forming the
 * difference of two large sums (float on the AVR would lose the residual to cancellation).
 */
#include "mecanav/calibration.h"

#include "mn_math.h"

mn_status_t mn_calib_r_init(mn_calib_r_t *cal, mn_real_t r0_m)
{
    if (cal == NULL) {
        return MN_ERR_NULL;
    }
    if (!mn_is_finite(r0_m)) {
        return MN_ERR_NONFINITE;
    }
    if (!(r0_m > 0)) {
        return MN_ERR_RANGE;
    }
    cal->r0_m = r0_m;
    cal->count = 0;
    cal->sum_gg = 0;
    cal->k = 0;
    cal->sse = 0;
    cal->initialised = true;
    return MN_OK;
}

mn_status_t mn_calib_r_add(mn_calib_r_t *cal, mn_real_t omega_wheels_radps, mn_real_t omega_gyro_radps)
{
    if (cal == NULL) {
        return MN_ERR_NULL;
    }
    if (!cal->initialised) {
        return MN_ERR_STATE;
    }
    if (!mn_is_finite(omega_wheels_radps) || !mn_is_finite(omega_gyro_radps)) {
        return MN_ERR_NONFINITE;
    }
    if (cal->count == UINT32_MAX) {
        return MN_ERR_OVERFLOW;
    }
    const mn_real_t g = omega_gyro_radps, y = omega_wheels_radps;
    mn_real_t s = cal->sum_gg + g * g;
    mn_real_t k = cal->k, sse = cal->sse;
    if (s > 0) {
        mn_real_t e_old = y - k * g;
        k = k + g * e_old / s;
        sse = sse + e_old * (y - k * g);
    } else {
        sse = sse + y * y; /* g = 0 so far: the model predicts 0 */
    }
    if (!mn_is_finite(s) || !mn_is_finite(k) || !mn_is_finite(sse)) {
        return MN_ERR_NONFINITE;
    }
    cal->sum_gg = s;
    cal->k = k;
    cal->sse = sse < 0 ? 0 : sse;
    cal->count++;
    return MN_OK;
}

mn_status_t mn_calib_r_add_wheels(mn_calib_r_t *cal, const mn_kinematics_t *kin, const mn_wheel_speeds_t *wheels,
                                  mn_real_t omega_gyro_radps)
{
    if (cal == NULL || kin == NULL || wheels == NULL) {
        return MN_ERR_NULL;
    }
    mn_chassis_speeds_t c;
    mn_status_t st = mn_kin_forward(kin, wheels, &c);
    if (st != MN_OK) {
        return st;
    }
    return mn_calib_r_add(cal, c.omega_radps, omega_gyro_radps);
}

mn_status_t mn_calib_r_result(const mn_calib_r_t *cal, mn_calib_r_result_t *out)
{
    if (cal == NULL || out == NULL) {
        return MN_ERR_NULL;
    }
    if (!cal->initialised || cal->count == 0 || !(cal->sum_gg > 0)) {
        return MN_ERR_STATE;
    }
    mn_calib_r_result_t r;
    r.scale = cal->k;
    r.r_m = cal->k * cal->r0_m;
    r.rms_residual_radps = mn_sqrt(cal->sse / (mn_real_t)cal->count);
    r.rms_residual_mps = r.rms_residual_radps * cal->r0_m;
    r.count = cal->count;
    *out = r;
    return MN_OK;
}
