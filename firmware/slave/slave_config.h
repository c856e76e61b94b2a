/*
 * firmware/slave/slave_config.h - tuning of the slave's RPM loops (reference motor: maxon RE 40
 * 24 V, 15:1 gearhead, 512-line encoder decoded x2; DESIGN section 4).
 */
#ifndef FW_SLAVE_CONFIG_H
#define FW_SLAVE_CONFIG_H

#include "hal/pins.h"
#include "mecanav/pid.h"

#define SLV_DT_S ((mn_real_t)1.0f / (mn_real_t)HAL_SLV_TICK_HZ)
#define SLV_GEAR_RATIO 15
#define SLV_SPEED_WINDOW 4u /* ticks (a power of two): 4 ms window -> 0.10 rad/s per count (x2) */
/* 2 pi / (1024 counts * 15) / (4 * 1 ms) */
#define SLV_RADPS_PER_WINDOW_COUNT \
    ((mn_real_t)(6.283185307179586 / ((double)HAL_SLV_ENC_COUNTS_PER_REV * SLV_GEAR_RATIO) / \
                 ((double)SLV_SPEED_WINDOW / HAL_SLV_TICK_HZ)))
#define SLV_LINK_TIMEOUT_MS 30u /* brake after 30 ms without a setpoint (budget 50 ms) */
/* Integer RPM loop (core pid_q.h mn_pidq_*): input unit = 1/8 encoder count per speed window
 * (0.0128 rad/s of the wheel), output unit = one PWM count (1/800 duty). */
#define SLV_SPEED_SUBUNITS 8
#define SLV_RADPS_PER_UNIT (SLV_RADPS_PER_WINDOW_COUNT / (mn_real_t)SLV_SPEED_SUBUNITS)
#define SLV_INPUT_MAX ((int16_t)(56.0 / SLV_RADPS_PER_UNIT)) /* 56 rad/s: above the 52.9 rad/s free speed */
/* Wheel free speed at full duty: 7580 rpm / 15 = 52.9 rad/s -> feedforward 1/52.9 per rad/s. */
#define SLV_WHEEL_FREE_RADPS 52.9f

static inline void slv_pid_config(mn_pid_config_t *c)
{
    c->kp = 0.04f;
    c->ki = 0.6f;
    c->kd = 0.0f;
    c->kff = 1.0f / SLV_WHEEL_FREE_RADPS;
    c->kfriction = 0.0f;
    c->friction_deadband_radps = 0.0f;
    c->d_filter_tau_s = 0.0f;
    c->integral_max = 0.5f;
    c->out_min = -1.0f;
    c->out_max = 1.0f;
    c->slew_per_s = 20.0f; /* full scale in 50 ms: the paper's "no sudden changes" */
}

#endif /* FW_SLAVE_CONFIG_H */
