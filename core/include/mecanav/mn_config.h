/*
 * mecanav/mn_config.h - compile-time configuration of the portable core.
 *
 * Every option has a default chosen for the target; override with -D on the compiler command line.
 * No system header is included here, so this file is also read by the Python binding generator.
 */
#ifndef MECANAV_MN_CONFIG_H
#define MECANAV_MN_CONFIG_H

/*
 * MN_REAL_IS_FLOAT: 1 selects 32-bit float for mn_real_t, 0 selects double.
 * Default: float on the microcontrollers (AVR has no 64-bit double in avr-gcc 5.4; the Cortex-M4
 * FPU is single precision), double on a PC (the host tests compare against WPILib to 1e-9).
 */
#ifndef MN_REAL_IS_FLOAT
#if defined(__AVR__) || defined(__arm__) || defined(__thumb__)
#define MN_REAL_IS_FLOAT 1
#else
#define MN_REAL_IS_FLOAT 0
#endif
#endif

#if (MN_REAL_IS_FLOAT != 0) && (MN_REAL_IS_FLOAT != 1)
#error "MN_REAL_IS_FLOAT must be 0 or 1"
#endif

/* Number of wheels of the drive. The core is written for four (the paper's robot). */
#define MN_WHEEL_COUNT 4

#endif /* MECANAV_MN_CONFIG_H */
