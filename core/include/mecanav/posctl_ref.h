/*
 * mecanav/posctl_ref.h - the position controller's reference pose, for logs and telemetry.
 *
 * The point of the current segment A -> B (mn_posctl.h) at the along-track position s of the
 * last step (clamped to 0..|AB|), with the heading of B: ref = A + clamp(s, 0, |AB|) t,
 * theta_ref = theta_B. With no path (count 0) the reference is the controller's start pose.
 * Used by the SIL's log and the firmware's MASTER_REFERENCE message, so both report the same thing.
 */
#ifndef MECANAV_POSCTL_REF_H
#define MECANAV_POSCTL_REF_H

#include "mecanav/mn_types.h"
#include "mecanav/pose.h"
#include "mecanav/posctl.h"

/* Reference of controller pc after a step that produced out. MN_ERR_NULL; MN_ERR_NONFINITE for
 * a non-finite out->along_m (ref untouched on error). */
mn_status_t mn_posctl_reference(const mn_posctl_t *pc, const mn_posctl_output_t *out, mn_pose2d_t *ref);

#endif /* MECANAV_POSCTL_REF_H */
