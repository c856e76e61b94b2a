/*
 * pid_common.h - private: what the float PID (pid.c) and its fixed-point twin (pid_q.c) share.
 */
#ifndef MECANAV_PID_COMMON_H
#define MECANAV_PID_COMMON_H

/* Which terms of the law are active (mn_pid_t.flags, mn_pidq_t.flags), from the configuration. */
enum {
    PID_F_I = 1u << 0,        /* ki > 0 */
    PID_F_D = 1u << 1,        /* kd > 0 */
    PID_F_DFILT = 1u << 2,    /* derivative low-pass on */
    PID_F_FF = 1u << 3,       /* kff > 0 */
    PID_F_FRIC = 1u << 4,     /* kfriction > 0 */
    PID_F_SLEW = 1u << 5      /* slew limit on */
};

#endif /* MECANAV_PID_COMMON_H */
