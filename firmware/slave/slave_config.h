/*
 * firmware/slave/slave_config.h - tuning of the slave's RPM loops (reference motor: maxon RE 40
 * 24 V, 15:1 gearhead, 512-line encoder decoded x2; robots/reference.toml).
 */
#ifndef FW_SLAVE_CONFIG_H
#define FW_SLAVE_CONFIG_H

#include "hal/pins.h"
#include "mecanav/pid.h"
#include "mecanav/traction.h"
#include "mecanav/tuning.h" /* the gains: robots/controller.toml [wheel_loop], generated */

#if HAL_SLV_TICK_HZ != MN_TUNE_MASTER_RPM_HZ || HAL_SLV_UART_BAUD != MN_TUNE_MASTER_SLAVE_BAUD
#error "robots/controller.toml [master] rpm_hz / slave_baud differ from hal/pins.h"
#endif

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
/* Wheel free speed at full duty: 7580 rpm / 15 = 52.9 rad/s (robots/reference.toml) -> feedforward
 * kff_free_speed_share / 52.9 per rad/s. */
#define SLV_WHEEL_FREE_RADPS ((mn_real_t)MN_TUNE_WHEEL_FREE_RADPS)

/* The PI of robots/controller.toml [wheel_loop], the same numbers as the SIL's (sil.c). */
static inline void slv_pid_config(mn_pid_config_t *c)
{
    c->kp = (mn_real_t)MN_TUNE_WHEEL_LOOP_KP;
    c->ki = (mn_real_t)MN_TUNE_WHEEL_LOOP_KI;
    c->kd = (mn_real_t)MN_TUNE_WHEEL_LOOP_KD;
    c->kff = (mn_real_t)MN_TUNE_WHEEL_LOOP_KFF_FREE_SPEED_SHARE / SLV_WHEEL_FREE_RADPS;
    c->kfriction = 0.0f;
    c->friction_deadband_radps = 0.0f;
    c->d_filter_tau_s = 0.0f;
    c->integral_max = (mn_real_t)MN_TUNE_WHEEL_LOOP_INTEGRAL_MAX;
    c->out_min = -(mn_real_t)MN_TUNE_WHEEL_LOOP_OUT_MAX;
    c->out_max = (mn_real_t)MN_TUNE_WHEEL_LOOP_OUT_MAX;
    c->slew_per_s = (mn_real_t)MN_TUNE_WHEEL_LOOP_SLEW_PER_S;
}

/* Traction control (core traction.h): the robot file's values and robots/controller.toml
 * [traction], in the RPM loop's units (speed SLV_RADPS_PER_UNIT, duty_lsb = one PWM count). */
static inline mn_status_t slv_traction_config(mn_trc_config_t *c, mn_real_t duty_lsb)
{
    const mn_trc_robot_t rb = {
        .mass_kg = (mn_real_t)MN_TUNE_ROBOT_ROBOT_MASS_KG,
        .wheel_radius_m = (mn_real_t)MN_TUNE_ROBOT_ROBOT_WHEEL_RADIUS_M,
        .wheel_inertia_kgm2 = (mn_real_t)MN_TUNE_ROBOT_ROBOT_WHEEL_INERTIA_KGM2,
        .rotor_inertia_kgm2 = (mn_real_t)MN_TUNE_ROBOT_MOTOR_ROTOR_INERTIA_KGM2,
        .gear_inertia_kgm2 = (mn_real_t)MN_TUNE_ROBOT_GEAR_INERTIA_KGM2,
        .gear_ratio = (mn_real_t)MN_TUNE_ROBOT_GEAR_RATIO,
        .gear_efficiency = (mn_real_t)MN_TUNE_ROBOT_GEAR_EFFICIENCY,
        .kt_nm_per_a = (mn_real_t)MN_TUNE_ROBOT_MOTOR_KT_NM_PER_A,
        .kv_rpm_per_v = (mn_real_t)MN_TUNE_ROBOT_MOTOR_KV_RPM_PER_V,
        .motor_resistance_ohm = (mn_real_t)MN_TUNE_ROBOT_MOTOR_RESISTANCE_OHM,
        .switch_resistance_ohm = (mn_real_t)MN_TUNE_ROBOT_DRIVER_SWITCH_RESISTANCE_OHM,
        .supply_v = (mn_real_t)MN_TUNE_ROBOT_DRIVER_SUPPLY_V,
        .current_limit_a = (mn_real_t)MN_TUNE_ROBOT_DRIVER_CURRENT_LIMIT_A,
        .no_load_current_a = (mn_real_t)MN_TUNE_ROBOT_MOTOR_NO_LOAD_CURRENT_A,
        .rolling_resistance = (mn_real_t)MN_TUNE_ROBOT_ROBOT_ROLLING_RESISTANCE,
    };
    const mn_status_t st = mn_trc_config_robot(c, &rb);
    c->slip_margin = (mn_real_t)MN_TUNE_TRACTION_SLIP_MARGIN;
    c->grip_use = (mn_real_t)MN_TUNE_TRACTION_GRIP_USE;
    c->release_per_s = (mn_real_t)MN_TUNE_TRACTION_RELEASE_PER_S;
    c->min_torque_duty = (mn_real_t)MN_TUNE_TRACTION_MIN_TORQUE_DUTY;
    c->speed_lsb_radps = SLV_RADPS_PER_UNIT;
    c->duty_lsb = duty_lsb; /* one PWM count (hal.h HAL_MOTOR_DUTY_MAX) */
    c->dt_s = SLV_DT_S;
    return st;
}

#endif /* FW_SLAVE_CONFIG_H */
