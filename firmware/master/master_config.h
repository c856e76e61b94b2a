/*
 * firmware/master/master_config.h - the master's robot constants and controller tuning
 * (reference robot: the same values as the plant's defaults, robots/reference.toml). The gains and
 * limits come from robots/controller.toml through the generated mecanav/tuning.h.
 */
#ifndef FW_MASTER_CONFIG_H
#define FW_MASTER_CONFIG_H

#include "hal/pins.h"
#include "mecanav/tuning.h"

#if HAL_MST_TICK_HZ != MN_TUNE_MASTER_POSITION_HZ || HAL_MST_SLAVE_BAUD != MN_TUNE_MASTER_SLAVE_BAUD
#error "robots/controller.toml [master] position_hz / slave_baud differ from hal/pins.h"
#endif

#define MST_DT_S (1.0f / (float)HAL_MST_TICK_HZ)
#define MST_LX_M 0.22f
#define MST_LY_M 0.25f
#define MST_WHEEL_RADIUS_M 0.0762f
#define MST_ENC_LINES 512
#define MST_ENC_DECODING 2 /* the slaves decode x2 (hal/pins.h) */
#define MST_GEAR_RATIO 15.0f
#define MST_TELEMETRY_DIV 5u      /* telemetry every 5 ticks = 20 Hz */
#define MST_SLAVE_TIMEOUT_TICKS 3u /* 3 ticks (2 status frames missing) without a slave status: stop */
#define MST_GYRO_DEAD_COUNT 10u

/* Start-up gyro bias calibration: the ADXRS450 is averaged for MST_GYRO_CAL_S at rest (all four
 * encoder counts unchanged, every gyro frame accepted, both slaves answering) before a START is
 * accepted; the mean is subtracted from every later reading. Anything else restarts the average.
 * robots/controller.toml [master] gyro_calibration_s, also the SIL's default `gyro_calibration_s`.
 * The cycle-measurement build (FW_BENCH) starts at once. Override with -DMST_GYRO_CAL_S=... */
#ifndef MST_GYRO_CAL_S
#ifndef FW_BENCH
#define MST_GYRO_CAL_S ((float)MN_TUNE_MASTER_GYRO_CALIBRATION_S)
#else
#define MST_GYRO_CAL_S 0.0f
#endif
#endif
#define MST_GYRO_CAL_TICKS ((uint16_t)(MST_GYRO_CAL_S * (float)HAL_MST_TICK_HZ + 0.5f))
#define MST_GYRO_BIAS_DIAG_LSB_RADPS 1e-5f /* fw_diag.gyro_bias: int16 in units of 1e-5 rad/s */

/* Position controller (robots/controller.toml [position_loop]): speed limits at power-up (2 m/s is
 * the paper's fastest run) until HOST_SET_LIMITS, gains, arrival tolerances, wheel setpoint limit
 * (below the 52.9 rad/s free speed: headroom for the RPM loop). */
#define MST_VMAX_MPS ((float)MN_TUNE_POSITION_LOOP_V_MAX_MPS)
#define MST_AMAX_MPS2 ((float)MN_TUNE_POSITION_LOOP_A_MAX_MPS2)
#define MST_OMEGA_MAX_RADPS ((float)MN_TUNE_POSITION_LOOP_OMEGA_MAX_RADPS)
#define MST_ALPHA_MAX_RADPS2 ((float)MN_TUNE_POSITION_LOOP_ALPHA_MAX_RADPS2)
#define MST_K_POS_PER_S ((float)MN_TUNE_POSITION_LOOP_K_POS_PER_S)
#define MST_K_CROSS_PER_S ((float)MN_TUNE_POSITION_LOOP_K_CROSS_PER_S)
#define MST_K_HEADING_PER_S ((float)MN_TUNE_POSITION_LOOP_K_HEADING_PER_S)
#define MST_POS_TOL_M ((float)MN_TUNE_POSITION_LOOP_POS_TOL_M)
#define MST_HEADING_TOL_RAD ((float)MN_TUNE_POSITION_LOOP_HEADING_TOL_RAD)
#define MST_CORNER_MAX_RAD ((float)MN_TUNE_POSITION_LOOP_CORNER_MAX_RAD)
#define MST_WHEEL_MAX_RADPS ((float)MN_TUNE_POSITION_LOOP_WHEEL_MAX_RADPS)

#endif /* FW_MASTER_CONFIG_H */
