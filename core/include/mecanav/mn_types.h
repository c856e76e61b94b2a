/*
 * mecanav/mn_types.h - scalar type, wheel order and status codes shared by every core module.
 *
 * Conventions (docs/conventions.md): robot frame x forward, y left, z up; heading theta
 * counter-clockwise from field x; SI units (m, s, rad, rad/s) at every interface.
 */
#ifndef MECANAV_MN_TYPES_H
#define MECANAV_MN_TYPES_H

/* MN_CDEF is defined only when the Python binding generator preprocesses the public headers:
 * system headers are skipped there because cffi knows the standard integer types itself. */
#ifndef MN_CDEF
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#endif
#include "mecanav/mn_config.h"

#if MN_REAL_IS_FLOAT
typedef float mn_real_t;
#else
typedef double mn_real_t;
#endif

/* Wheel order everywhere: front-left, front-right, rear-left, rear-right (WPILib's order). */
typedef enum mn_wheel_index {
    MN_WHEEL_FL = 0,
    MN_WHEEL_FR = 1,
    MN_WHEEL_RL = 2,
    MN_WHEEL_RR = 3
} mn_wheel_index_t;

/*
 * Status of every fallible core call. VERIFY semantics: bad input returns a code and leaves the
 * callee's state unchanged; nothing in the core aborts.
 */
typedef enum mn_status {
    MN_OK = 0,
    MN_ERR_NULL = 1,      /* a required pointer was NULL */
    MN_ERR_NONFINITE = 2, /* an input was NaN or infinite */
    MN_ERR_RANGE = 3,     /* an input outside its documented range (dt <= 0, radius <= 0, ...) */
    MN_ERR_SINGULAR = 4,  /* a layout or matrix that cannot be inverted */
    MN_ERR_STATE = 5,     /* the object is not initialised or in the wrong mode */
    MN_ERR_FRAME = 6,     /* wire protocol: malformed frame */
    MN_ERR_CRC = 7,       /* wire protocol: CRC mismatch */
    MN_ERR_OVERFLOW = 8   /* a caller buffer is too small */
} mn_status_t;

/* Short English name of a status code ("ok", "null pointer", ...); never NULL. */
const char *mn_status_str(mn_status_t status);

#endif /* MECANAV_MN_TYPES_H */
