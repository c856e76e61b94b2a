/*
 * mecanav/traction.h - traction control: the slip-limited wheel loop (each slave, every RPM tick)
 * and the master's grip estimate (every position tick). Equations: docs/derivations/traction.md.
 *
 * Wheel loop (mn_trc_*, integers only: it runs inside the ATmega32's 1 kHz RPM loop)
 *   Each tick the wheel's torque above its back-EMF is known from the duty applied in the last
 *   tick and the measured speed, through the nominal DC motor model:
 *       du = clamp(u_prev - k_e w, +-du_lim) - sign(w) du_fric   (duty; torque = K_tau du at the wheel)
 *   Both du and the speed w pass the same two cascaded first-order low-passes L (time constant
 *   T = 2^MN_TRC_FILTER_LOG2 = 16 ticks each, a constant shift on the AVR); the speed's derivative is alpha = (L w - L^2 w) / T = L^2(dw/dt),
 *   compared with du_f = L^2 du (the same filter on both sides of the test). A wheel that grips moves its
 *   share m_w of the chassis, so its torque is at least (J_w + m_w r^2) alpha; a wheel that
 *   accelerates faster than that torque can accelerate its share is slipping:
 *       slip (+)  du_f >  du_min  and  (J_th / K_tau) alpha > du_f,   J_th = J_w + m_w r^2 / (1 + margin)
 *       slip (-)  du_f < -du_min  and  (J_th / K_tau) alpha < du_f    (the same for negative torque)
 *   While it slips, the floor's torque is ground = du_f - (J_w / K_tau) alpha, and the torque that
 *   accelerates the wheel with the chassis at that force is ground (1 + J_w / (m_w r^2)); the
 *   torque cap in that direction drops to grip_use times it (never below du_min). While it grips
 *   the cap rises by release_per_s (duty per second) back to du_lim. While a cap cuts the request
 *   the test uses three times the margin: a wheel held below its share is moved by the others,
 *   which the plain test cannot tell from a slip (it would hold the cap down for good). The duty the wheel's PID asks
 *   for is clamped to k_e w - cap(-) .. k_e w + cap(+): torque reduced while the wheel runs away,
 *   restored when it grips, on acceleration (TCS) and braking (ABS) alike.
 *   Units across the interface: speeds in int16 counts of speed_lsb_radps, duties in int16 counts
 *   of duty_lsb (the same units as the wheel loop's mn_pidq, mecanav/pid_q.h).
 *
 * Grip estimate (mn_grip_*, float, on the master)
 *   One straight-ahead acceleration limit a_grip (m/s^2) for the floor under the robot; the
 *   controller does not know mu. A slip episode (a slave reports slip, and the limit was not
 *   lowered within hold_s: a slip that lasts longer counts once per hold_s) lowers it to what
 *   the robot achieved, a_meas = (|dvx| + |dvy|) / (MN_GRIP_WINDOW dt) from the measured
 *   robot-frame velocity over the last MN_GRIP_WINDOW ticks (the straight-ahead equivalent of the
 *   acceleration in that direction, traction.md), but by no more than the factor backoff per
 *   episode and never below a_min:  a_grip = max(a_min, min(a_grip, max(backoff a_grip, a_meas))).
 *   hold_s after the last slip report it rises by recover_mps2_per_s back to a_max. mu_est = a_grip /
 *   (0.71 g) is the friction coefficient the limit implies (the mecanum bound, traction.md).
 *   The position controller turns a_grip into its direction-dependent limits
 *   (mn_posctl_set_grip, posctl.h).
 */
#ifndef MECANAV_TRACTION_H
#define MECANAV_TRACTION_H

#include "mecanav/mn_types.h"

/* ---- wheel loop ---------------------------------------------------------------------------- */

#define MN_TRC_FILTER_LOG2 4 /* low-pass time constant: 16 ticks */

typedef struct mn_trc_config {
    mn_real_t wheel_inertia_kgm2;  /* > 0, wheel + rotor and gear reflected through the ratio, at the wheel */
    mn_real_t mass_share_kg;       /* > 0, chassis mass one wheel moves when it grips (mass / 4) */
    mn_real_t wheel_radius_m;      /* > 0 */
    mn_real_t torque_per_duty_nm;  /* > 0, wheel torque per unit of duty above back-EMF: ratio eff kt V / R */
    mn_real_t brake_torque_ratio;  /* 1 .. 3, the same against the wheel's motion over along it: (2 - eff) / eff
                                      (the gear's loss opposes the motion: it helps a braking motor) */
    mn_real_t emf_duty_per_radps;  /* > 0, duty that balances the back-EMF per rad/s of the wheel: ke ratio / V */
    mn_real_t current_limit_duty;  /* (0, 1], the driver's current limit as duty above back-EMF: I R / V */
    mn_real_t friction_duty;       /* 0 .. 0.2, the torque that friction takes, as duty above back-EMF:
                                      the motor's no-load current I0 R / V plus the rolling resistance
                                      c_rr (m g / 4) r / K_tau; it opposes the motion */
    mn_real_t slip_margin;         /* 0.05 .. 3, detection margin on the grip inertia */
    mn_real_t grip_use;            /* 0.3 .. 1, share of the floor's torque the cap keeps */
    mn_real_t release_per_s;       /* 0.01 .. 100, duty per second the cap rises while the wheel grips */
    mn_real_t min_torque_duty;     /* 0 .. 0.5, no detection below this |duty above back-EMF| */
    mn_real_t speed_lsb_radps;     /* > 0, rad/s of one speed count */
    mn_real_t duty_lsb;            /* (0, 0.1], duty of one output count */
    mn_real_t dt_s;                /* (0, 0.1], the loop's period */
} mn_trc_config_t;

enum {
    MN_TRC_SLIP_POS = 1u << 0,   /* slipping with positive torque */
    MN_TRC_SLIP_NEG = 1u << 1,   /* slipping with negative torque */
    MN_TRC_SLIP_DRIVE = 1u << 2, /* torque along the wheel's motion (accelerating: TCS) */
    MN_TRC_SLIP_BRAKE = 1u << 3  /* torque against it (braking: ABS) */
};

typedef struct mn_trc {
    /* coefficients (from the configuration at init); int16 so that every product is one
     * 16 x 16 -> 32 bit multiply on the AVR */
    uint16_t ke_q16;     /* duty LSB per speed LSB, Q16 (< 1 duty LSB per speed LSB) */
    int16_t c_th_q10;    /* (J_th / K_tau) / T: duty LSB per speed LSB of (L w - L^2 w), Q10 */
    int16_t c_w_q10;     /* (J_w / K_tau) / T */
    int16_t c_th_b_q10;  /* the same two with the braking torque (K_tau brake_torque_ratio) */
    int16_t c_w_b_q10;
    int16_t c_thl_q10;   /* the threshold while a cap holds the wheel: margin 3 x slip_margin */
    int16_t c_thl_b_q10;
    int16_t c_g_q8;      /* grip_use, Q8 */
    int16_t du_lim;      /* current limit, duty LSB */
    int16_t fric;        /* friction, duty LSB */
    int16_t du_min_q6;   /* duty LSB Q6 */
    int16_t du_lim_q6;
    int16_t release_q6;  /* cap increase per tick, duty LSB Q6 */
    /* state: int16 throughout (the AVR's cheap width) */
    bool primed;
    bool limited;        /* the last step's request was cut by a cap */
    int16_t u_prev;      /* duty applied in the last tick, duty LSB */
    int16_t w_prev;      /* speed in the last tick */
    int16_t h_q4;        /* w - L w, speed LSB Q4 (from the speed's increments: no full-range state) */
    int16_t z_q4;        /* L (w - L w) = L w - L^2 w = T L^2(dw/dt), speed LSB Q4 */
    int16_t d1_q6;       /* L du, duty LSB Q6 */
    int16_t f_q6;        /* L^2 du */
    int16_t cap_pos_q6;  /* torque caps, duty LSB Q6, du_min .. du_lim */
    int16_t cap_neg_q6;
    uint8_t slip;        /* MN_TRC_SLIP_* of the last step */
    uint8_t latched;     /* MN_TRC_SLIP_* since the last mn_trc_take_events */
    uint16_t slip_ticks; /* ticks with slip since init (saturates) */
} mn_trc_t;

/* The robot's part of a configuration (the physical fields above) from its data sheet values:
 *   wheel_inertia = J_wheel + (J_rotor + J_gear) ratio^2,  mass_share = mass / 4,
 *   torque_per_duty = ratio eff kt V / R,  brake_torque_ratio = (2 - eff) / eff,
 *   emf_duty_per_radps = ratio / (kv V),  friction_duty = I0 R / V + c_rr (m g / 4) r / torque_per_duty,
 *   current_limit_duty = I_lim R / V   (R = motor + two driver switches; kv in rad/s per V)
 * The other fields are left as they are. MN_ERR_NULL, MN_ERR_NONFINITE, MN_ERR_RANGE (a value <= 0,
 * eff > 1); cfg unchanged on error. */
typedef struct mn_trc_robot {
    mn_real_t mass_kg, wheel_radius_m, wheel_inertia_kgm2, rotor_inertia_kgm2, gear_inertia_kgm2;
    mn_real_t gear_ratio, gear_efficiency, kt_nm_per_a, kv_rpm_per_v, motor_resistance_ohm;
    mn_real_t switch_resistance_ohm, supply_v, current_limit_a;
    mn_real_t no_load_current_a, rolling_resistance;
} mn_trc_robot_t;
mn_status_t mn_trc_config_robot(mn_trc_config_t *cfg, const mn_trc_robot_t *robot);

/* Check a configuration: MN_OK, MN_ERR_NULL, MN_ERR_NONFINITE, MN_ERR_RANGE (a field outside its
 * range above, or coefficients that do not fit the integer step). */
mn_status_t mn_trc_check_config(const mn_trc_config_t *cfg);

/* Validate cfg and build the integer loop, caps open (du_lim). t untouched on error. */
mn_status_t mn_trc_init(mn_trc_t *t, const mn_trc_config_t *cfg);

/* Forget the filters and open the caps (the motor was stopped or coasted); duty_lsb = the duty
 * being applied now. */
mn_status_t mn_trc_reset(mn_trc_t *t, int16_t duty_lsb);

/* One tick: the duty the wheel's PID asks for and the speed measured this tick -> the duty to
 * apply (the request clamped by the caps). Integer inputs are always valid (speeds beyond
 * +-16383 LSB are taken as +-16383): no status. */
int16_t mn_trc_step(mn_trc_t *t, int16_t duty_request_lsb, int16_t speed_lsb);

/* The slip flags seen since the last call (cleared by it). */
uint8_t mn_trc_take_events(mn_trc_t *t);

/* ---- grip estimate (master) ---------------------------------------------------------------- */

typedef struct mn_grip_config {
    mn_real_t a_max_mps2;          /* > 0, the limit without slip (the route's acceleration) */
    mn_real_t a_min_mps2;          /* (0, a_max], never below this */
    mn_real_t backoff;             /* 0.3 .. 0.95, factor on the limit per slip episode */
    mn_real_t recover_mps2_per_s;  /* 0 .. 100, rise after hold_s without slip */
    mn_real_t hold_s;              /* 0.01 .. 10, a slip episode's length; no rise within it */
} mn_grip_config_t;

enum { MN_GRIP_WINDOW = 8 }; /* position ticks of measured velocity kept */

typedef struct mn_grip {
    mn_grip_config_t cfg;
    mn_real_t a_grip_mps2;   /* straight-ahead acceleration limit in use */
    mn_real_t since_slip_s;  /* time since the last slip report */
    mn_real_t since_cut_s;   /* time since the limit was last lowered */
    mn_real_t mu_est;        /* a_grip / (0.71 g) */
    uint16_t episodes;       /* slip episodes so far */
    mn_real_t a_meas_mps2;   /* straight-ahead equivalent of the acceleration measured over the window */
    mn_real_t vx_hist[MN_GRIP_WINDOW]; /* robot-frame velocity history (oldest at hist_pos) */
    mn_real_t vy_hist[MN_GRIP_WINDOW];
    uint8_t hist_pos;
    uint8_t hist_n;
} mn_grip_t;

/* The mecanum bound: straight-ahead acceleration per unit of mu, g cos(45 deg) (traction.md). */
#define MN_GRIP_STRAIGHT_PER_MU_MPS2 MN_R(6.934348)

mn_status_t mn_grip_check_config(const mn_grip_config_t *cfg);

/* Validate cfg, start at a_max. g untouched on error. */
mn_status_t mn_grip_init(mn_grip_t *g, const mn_grip_config_t *cfg);

/* One position tick: slip = a slave reported slip since the last tick; vx, vy = the robot-frame
 * velocity the odometry measured this tick. MN_ERR_NULL, MN_ERR_NONFINITE, MN_ERR_RANGE (dt <= 0). */
mn_status_t mn_grip_update(mn_grip_t *g, bool slip, mn_real_t vx_mps, mn_real_t vy_mps, mn_real_t dt_s);

#endif /* MECANAV_TRACTION_H */
