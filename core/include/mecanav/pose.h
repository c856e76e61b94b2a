/*
 * mecanav/pose.h - planar pose in the field frame.
 *
 * Field frame: x, y on the floor, z up; theta counter-clockwise from field +x to robot +x
 * (ROS REP-103). Shared by odometry and the position controller.
 */
#ifndef MECANAV_POSE_H
#define MECANAV_POSE_H

#include "mecanav/mn_types.h"

typedef struct mn_pose2d {
    mn_real_t x_m;       /* field frame */
    mn_real_t y_m;       /* field frame */
    mn_real_t theta_rad; /* heading, wrapped to [-pi, pi) by the modules that produce it */
} mn_pose2d_t;

#endif /* MECANAV_POSE_H */
