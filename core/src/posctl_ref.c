/* core/src/posctl_ref.c - see mecanav/posctl_ref.h. */
#include "mecanav/posctl_ref.h"

#include "mn_math.h"

mn_status_t mn_posctl_reference(const mn_posctl_t *pc, const mn_posctl_output_t *out, mn_pose2d_t *ref)
{
    if (pc == NULL || out == NULL || ref == NULL) {
        return MN_ERR_NULL;
    }
    if (!mn_is_finite(out->along_m)) {
        return MN_ERR_NONFINITE;
    }
    if (pc->count == 0) {
        *ref = pc->start;
        return MN_OK;
    }
    uint8_t i = out->target_index < pc->count ? out->target_index : (uint8_t)(pc->count - 1u);
    mn_real_t ax = i == 0 ? pc->start.x_m : pc->wp[i - 1u].x_m;
    mn_real_t ay = i == 0 ? pc->start.y_m : pc->wp[i - 1u].y_m;
    mn_real_t s = out->along_m;
    s = s < MN_R(0.0) ? MN_R(0.0) : (s > pc->seg_len_m[i] ? pc->seg_len_m[i] : s);
    ref->x_m = ax + s * pc->seg_ux[i];
    ref->y_m = ay + s * pc->seg_uy[i];
    ref->theta_rad = pc->wp[i].theta_rad;
    return MN_OK;
}
