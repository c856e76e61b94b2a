/*
 * mecanav/plant.h - physics plant of the four-wheel mecanum robot (host only, double precision).
 *
 * What it models (equations and sources: docs/plant.md):
 *  - planar rigid body (mass, yaw inertia) driven by four wheel contacts;
 *  - per contact, a friction force along the roller-constrained direction a_i from the contact's
 *    slip velocity s_i (regularised Coulomb: F = -mu N s / sqrt(s^2 + eps^2)), bounded by mu times
 *    the wheel's normal load; rolling resistance along the free (roller) direction b_i;
 *  - normal loads: static share plus load transfer from the chassis acceleration (CG height);
 *  - per wheel a DC motor (R, L, kt, kv, rotor inertia, Coulomb + viscous friction) through a
 *    gearhead (ratio, efficiency) driven by an LMD18200 (averaged PWM voltage, two switch
 *    resistances in the current path, current limit, brake, thermal flag and shutdown);
 *  - encoder on the motor shaft (quadrature levels, x4 counts, edge times inside a step);
 *  - ADXRS450 gyro (noise density, bias + random-walk drift, bandwidth, 80 LSB/(deg/s),
 *    +-300 deg/s saturation) and an optional planar accelerometer;
 *  - a floor friction map and unit-to-unit spread drawn from a seed.
 *
 * Conventions are the core's (mn_types.h, kinematics.h): robot frame x forward, y left, heading
 * counter-clockwise from field x, wheel order FL, FR, RL, RR, roller angle gamma_i measured from
 * the drive direction to the roller axis a_i (the direction in which the roller cannot slide);
 * standard X layout gamma = -pi/4, +pi/4, +pi/4, -pi/4. A positive wheel speed drives the robot
 * along the wheel's drive direction (+x); DIR = 1 with PWM on drives the wheel positive, the
 * mirror mounting of the left and right motors is hidden.
 *
 * Integration: mnp_step(dt) runs ceil(dt / substep_s) equal substeps; in each one the motor
 * current is advanced with the exact solution of L di/dt = v - R i - e (stable for any step),
 * velocities by explicit Euler with the forces of the substep's start, positions and angles
 * with the mean of the old and new velocity, work terms with the same mean velocities.
 * No allocation, no global state, deterministic for a seed and a sequence of inputs and dts.
 *
 * The structs below are public so that C and Python can read the outputs directly; treat every
 * field of mnp_plant_t as read-only and change it only through the functions.
 */
#ifndef MECANAV_PLANT_H
#define MECANAV_PLANT_H

#include "mecanav/mn_types.h"

enum {
    MNP_WHEELS = 4,               /* = MN_WHEEL_COUNT */
    MNP_FLOOR_MAX_REGIONS = 16,   /* capacity of the friction map */
    MNP_EDGE_CAPACITY = 256       /* encoder edges kept per wheel per mnp_step() */
};

/* ---- parameters ---------------------------------------------------------------------------- */

/*
 * Every parameter of the plant. mnp_params_default() fills the reference robot's values (the source
 * of each is in plant_params.c and docs/plant.md); robots/reference.toml lists the same values
 * under the keys of the parameter table (mnp_param_desc()).
 */
typedef struct mnp_params {
    /* chassis */
    double mass_kg;                  /* total robot mass */
    double yaw_inertia_kgm2;         /* about the vertical axis through the CG */
    double lx_m;                     /* half wheelbase: wheels at x = +-lx */
    double ly_m;                     /* half track: wheels at y = +-ly */
    double cg_height_m;              /* CG above the floor (load transfer) */
    double wheel_radius_m;           /* nominal, before spread */
    double wheel_inertia_kgm2;       /* one wheel (hub + rollers + gearhead output) about its axle */
    double roller_angle_rad[4];      /* gamma per wheel FL, FR, RL, RR; |gamma| < pi/2 */
    double rolling_resistance;       /* coefficient c_rr of the rollers' free direction */
    double floor_mu;                 /* friction coefficient where no floor region applies */
    /* motor (one per wheel) */
    double motor_resistance_ohm;     /* terminal resistance */
    double motor_inductance_h;       /* terminal inductance */
    double motor_kt_nm_per_a;        /* torque constant */
    double motor_kv_rpm_per_v;       /* speed constant (back-EMF = speed / kv) */
    double motor_rotor_inertia_kgm2;
    double motor_no_load_current_a;  /* with motor_no_load_speed_rpm: gives the friction torque */
    double motor_no_load_speed_rpm;
    double motor_viscous_share;      /* share of the no-load friction torque that is viscous (0..1) */
    /* gearhead */
    double gear_ratio;               /* motor turns per wheel turn */
    double gear_efficiency;          /* 0 < eta <= 1 */
    double gear_inertia_kgm2;        /* gearhead input, at the motor shaft */
    /* driver (LMD18200) */
    double driver_switch_resistance_ohm; /* one switch; two are in the current path */
    double driver_current_limit_a;   /* |i| is held at or below this */
    double driver_supply_v;          /* nominal supply (the battery voltage is an input) */
    double driver_sense_a_per_a;     /* current-sense output, A per A of motor current */
    double driver_thermal_resistance_k_per_w; /* junction to ambient, heatsink included */
    double driver_thermal_time_constant_s;
    double driver_ambient_c;
    double driver_warning_c;         /* thermal flag output goes active at this junction temperature */
    double driver_shutdown_c;        /* all switches off at this temperature ... */
    double driver_shutdown_hysteresis_k; /* ... until it has cooled by this much */
    /* encoder (motor shaft) */
    uint32_t encoder_cpr;            /* counts per turn per channel (x4 = 4 * cpr edges) */
    /* gyro (ADXRS450) */
    double gyro_noise_density_dps_rthz;
    double gyro_bias_sigma_dps;      /* spread of the initial bias, drawn from the seed */
    double gyro_bias_drift_dps_rts;  /* random-walk density of the bias, deg/s per sqrt(s) */
    double gyro_lsb_per_dps;
    double gyro_range_dps;           /* saturation, symmetric */
    double gyro_bandwidth_hz;        /* -3 dB of the output filter (two real poles) */
    /* accelerometer (optional, robot-frame x and y at the CG) */
    uint32_t accel_enabled;          /* 0 or 1 */
    double accel_noise_density_mps2_rthz;
    double accel_bias_sigma_mps2;
    double accel_bandwidth_hz;       /* one real pole */
    double accel_range_mps2;         /* saturation of the reading, symmetric */
    /* unit-to-unit spread: each unit's value is nominal * (1 + U(-f, f)) */
    double spread_wheel_radius;      /* f for each wheel radius */
    double spread_motor_constants;   /* f for kt (= 1/kv, drawn together) and R of each motor */
    double spread_friction;          /* f for motor friction and rolling resistance of each wheel */
    /* integration */
    double substep_s;                /* largest substep */
    double slip_eps_mps;             /* regularisation speed of contact friction */
    double friction_eps_radps;       /* regularisation speed of motor/gear Coulomb friction */
    uint32_t record_edges;           /* 1: fill mnp_encoder_t.edge[] (PIL); 0: counts/levels only */
} mnp_params_t;

/* Fill *p with the reference robot (docs/plant.md "Reference hardware"). MN_ERR_NULL for NULL. */
mn_status_t mnp_params_default(mnp_params_t *p);

/* MN_OK when every parameter is in its table range (mnp_param_desc) and the driver's thermal
 * levels are ordered (ambient < shutdown - hysteresis, warning <= shutdown), else MN_ERR_RANGE
 * (MN_ERR_NONFINITE for NaN/inf); *bad_index (may be NULL) receives the first bad entry. */
mn_status_t mnp_params_check(const mnp_params_t *p, uint32_t *bad_index);

/* Parameter table: one entry per scalar of mnp_params_t, key "section.name" as in a robot TOML. */
typedef enum mnp_param_kind {
    MNP_PARAM_REAL = 0,    /* a double */
    MNP_PARAM_UINT = 1     /* a uint32_t; min/max are integers */
} mnp_param_kind_t;

typedef struct mnp_param_desc {
    const char *key;       /* e.g. "motor.resistance_ohm" */
    const char *unit;      /* SI unit or "1" */
    const char *source;    /* where the default comes from ("*" marks an assumption) */
    double min;            /* allowed closed range */
    double max;
    uint32_t offset;       /* byte offset in mnp_params_t */
    uint32_t kind;         /* mnp_param_kind_t */
} mnp_param_desc_t;

uint32_t mnp_param_count(void);
/* NULL when index >= mnp_param_count(). */
const mnp_param_desc_t *mnp_param_desc(uint32_t index);
/* Index of key, or MN_ERR_RANGE when there is no such key. */
mn_status_t mnp_param_find(const char *key, uint32_t *index);
/* Set / get one parameter by table index. Set rejects NaN/inf (MN_ERR_NONFINITE), values outside
 * [min, max] or non-integers for UINT entries (MN_ERR_RANGE) and leaves *p unchanged then. */
mn_status_t mnp_param_set(mnp_params_t *p, uint32_t index, double value);
mn_status_t mnp_param_get(const mnp_params_t *p, uint32_t index, double *value);

/* ---- floor --------------------------------------------------------------------------------- */

/* Axis-aligned rectangle of the field with its own friction coefficient. */
typedef struct mnp_floor_region {
    double x_min_m, y_min_m, x_max_m, y_max_m;
    double mu;
} mnp_floor_region_t;

/* Friction map: where several regions contain a point the last one added wins; elsewhere
 * default_mu applies. */
typedef struct mnp_floor {
    double default_mu;
    uint32_t count;
    mnp_floor_region_t region[MNP_FLOOR_MAX_REGIONS];
} mnp_floor_t;

/* Uniform floor of friction mu (0 <= mu <= 3). */
mn_status_t mnp_floor_init(mnp_floor_t *floor, double mu);
/* Add a region; MN_ERR_RANGE for min > max or mu outside [0, 3], MN_ERR_OVERFLOW when full. */
mn_status_t mnp_floor_add_rect(mnp_floor_t *floor, double x_min_m, double y_min_m,
                               double x_max_m, double y_max_m, double mu);
/* Friction coefficient at field point (x, y). */
mn_status_t mnp_floor_mu_at(const mnp_floor_t *floor, double x_m, double y_m, double *mu);

/* ---- inputs -------------------------------------------------------------------------------- */

typedef struct mnp_pose {
    double x_m;
    double y_m;
    double theta_rad;
} mnp_pose_t;

/* One LMD18200 as the firmware drives it. PWM duty is the averaged high time of the PWM pin.
 *   brake = 0: the bridge drives +battery (dir = 1) or -battery (dir = 0) for the duty's share of
 *              the time and shorts the motor through the two high-side switches for the rest
 *              (sign-magnitude PWM): averaged terminal voltage = (dir ? +1 : -1) * duty * V_bat.
 *   brake = 1: duty >= 0.5: both high-side switches on (short-circuit brake);
 *              duty <  0.5: all switches off (the current decays through the body diodes into
 *              the supply, then the motor coasts open-circuit; a back-EMF above the supply
 *              drives current through the diodes, which the current limit does not act on).
 * Thermal shutdown of a driver acts as the all-off state. */
typedef struct mnp_motor_input {
    double pwm_duty;   /* 0..1 */
    uint8_t dir;       /* 0 or 1 */
    uint8_t brake;     /* 0 or 1 */
} mnp_motor_input_t;

typedef struct mnp_inputs {
    mnp_motor_input_t motor[4];  /* wheel order FL, FR, RL, RR */
    double battery_v;            /* 0 .. 100 */
} mnp_inputs_t;

/* ---- outputs ------------------------------------------------------------------------------- */

/* One quadrature edge: time from the start of the last mnp_step(), levels after the edge. */
typedef struct mnp_edge {
    double t_s;
    int64_t count;      /* x4 count after the edge */
    uint8_t a;          /* channel A level after the edge */
    uint8_t b;          /* channel B level after the edge */
    int8_t step;        /* +1 or -1 */
} mnp_edge_t;

/* Encoder of one motor. Forward rotation: (A,B) = 00 -> 10 -> 11 -> 01 -> 00 (A leads B). */
typedef struct mnp_encoder {
    int64_t count;                       /* cumulative x4 count since mnp_init */
    uint8_t a;                           /* current channel levels */
    uint8_t b;
    uint32_t edge_count;                 /* edges stored in edge[] during the last step (0 unless
                                            params.record_edges) */
    uint32_t edges_dropped;              /* edges of the last step beyond MNP_EDGE_CAPACITY */
    mnp_edge_t edge[MNP_EDGE_CAPACITY];  /* in time order */
} mnp_encoder_t;

/* Values drawn for this unit from the seed (nominal * (1 + spread)). */
typedef struct mnp_unit {
    double wheel_radius_m[4];
    double motor_kt_nm_per_a[4];         /* back-EMF constant (V s/rad) drawn with the same factor */
    double motor_ke_vs_per_rad[4];
    double motor_resistance_ohm[4];
    double motor_coulomb_nm[4];          /* motor + gear Coulomb friction at the motor shaft */
    double motor_viscous_nms[4];         /* viscous friction at the motor shaft, N m s/rad */
    double rolling_resistance[4];
    double gyro_bias0_dps;               /* initial gyro bias */
    double accel_bias_mps2[2];
} mnp_unit_t;

/* Energy ledger since mnp_init (J): supply = copper + driver + friction + gear + slip + rolling
 * + change of kinetic and magnetic energy. kinetic_j and magnetic_j are the current values. */
typedef struct mnp_energy {
    double supply_j;          /* averaged terminal power of the four bridges, integrated */
    double motor_copper_j;    /* i^2 R in the windings */
    double driver_j;          /* i^2 * 2 R_switch */
    double motor_friction_j;  /* Coulomb + viscous at the motor shafts */
    double gear_loss_j;
    double slip_j;            /* contact friction times slip velocity */
    double rolling_j;         /* rolling resistance */
    double kinetic_j;         /* chassis + rotating parts, now */
    double kinetic0_j;        /* at mnp_init */
    double magnetic_j;        /* sum of L i^2 / 2, now */
} mnp_energy_t;

typedef struct mnp_plant {
    /* configuration */
    mnp_params_t params;
    mnp_floor_t floor;
    mnp_unit_t unit;
    double wheel_x_m[4], wheel_y_m[4];   /* contact points, robot frame */
    double ax[4], ay[4];                 /* roller-constrained direction a_i, robot frame */
    double bx[4], by[4];                 /* free (rolling) direction b_i, robot frame */
    double j_motor_kgm2;                 /* rotor + gear + wheel / ratio^2, at the motor shaft */
    double counts_per_rad;               /* x4 counts per motor radian */
    uint64_t rng[4];                     /* xoshiro256** state */
    double rng_spare;                    /* second Box-Muller normal */
    uint32_t rng_has_spare;
    uint64_t accel_rng[4];               /* the accelerometer's own stream (its bias and noise):
                                            enabling it leaves every other draw as it was */
    uint32_t initialised;                /* 1 after mnp_init */
    double cache_h_s;                    /* substep the exponentials below belong to */
    double cache_exp[4];                 /* exp(-h R_total / L) per motor */
    double cache_gyro_alpha;             /* exp(-2 pi f_pole h) */
    double cache_accel_alpha;

    /* true state (field frame unless noted) */
    double t_s;                          /* simulated time since mnp_init */
    mnp_pose_t pose;
    double vx_mps, vy_mps;               /* field-frame velocity of the CG */
    double omega_radps;                  /* yaw rate */
    double motor_angle_rad[4];           /* motor shaft angle since init */
    double motor_speed_radps[4];
    double motor_current_a[4];           /* positive drives the wheel forward */

    /* outputs of the last step */
    double body_vx_mps, body_vy_mps;     /* robot-frame velocity of the CG */
    double body_ax_mps2, body_ay_mps2;   /* robot-frame acceleration of the CG (last substep) */
    double wheel_angle_rad[4];           /* = motor angle / ratio */
    double wheel_speed_radps[4];
    double motor_voltage_v[4];           /* averaged terminal voltage applied by the bridge */
    double driver_sense_a[4];            /* LMD18200 current-sense output current, A */
    double driver_temp_c[4];             /* junction temperature */
    uint8_t driver_thermal_flag[4];      /* 1 while the junction is at or above the warning level */
    uint8_t driver_shutdown[4];          /* 1 while thermal shutdown holds the bridge off */
    double slip_mps[4];                  /* contact slip velocity along a_i (m/s) */
    double normal_load_n[4];
    double friction_force_n[4];          /* along a_i, on the robot */
    double rolling_force_n[4];           /* along b_i, on the robot */
    double mu[4];                        /* floor friction under each wheel */
    mnp_encoder_t enc[4];
    /* gyro */
    double gyro_true_radps;              /* true yaw rate at the end of the step */
    double gyro_bias_dps;                /* current bias (drifts) */
    double gyro_filter_dps[2];           /* filter states */
    int16_t gyro_rate_lsb;               /* reading as the chip reports it */
    double gyro_rate_radps;              /* the same reading in rad/s (gyro_rate_lsb / lsb_per_dps) */
    uint32_t gyro_saturated;             /* 1 when the reading hit the range */
    /* accelerometer (zero when disabled) */
    double accel_filter_mps2[2];
    double accel_mps2[2];                /* robot-frame x, y reading */

    mnp_energy_t energy;
} mnp_plant_t;

/*
 * Initialise a plant at rest at *pose (NULL: origin). floor NULL: uniform floor of
 * params->floor_mu. Draws the unit-to-unit spread and the sensor biases from seed.
 * MN_ERR_NULL, MN_ERR_NONFINITE or MN_ERR_RANGE (see mnp_params_check) leave *plant unchanged.
 */
mn_status_t mnp_init(mnp_plant_t *plant, const mnp_params_t *params, const mnp_floor_t *floor,
                     uint64_t seed, const mnp_pose_t *pose);

/*
 * Advance by dt_s (0 < dt_s <= 1 s) with the inputs held. Bad inputs (NULL, NaN, duty outside
 * [0, 1], dir/brake other than 0/1, battery outside [0, 100] V, dt outside range) return an error
 * and leave the plant unchanged; MN_ERR_STATE before mnp_init.
 */
mn_status_t mnp_step(mnp_plant_t *plant, const mnp_inputs_t *inputs, double dt_s);

/* Replace the friction map (e.g. a scenario switching floors). */
mn_status_t mnp_set_floor(mnp_plant_t *plant, const mnp_floor_t *floor);

/* Inputs that make all four bridges coast (PWM 0, brake 0) at the given battery voltage. */
mn_status_t mnp_inputs_idle(mnp_inputs_t *inputs, double battery_v);

/*
 * The drive of one wheel alone, for another mechanics engine (the MuJoCo cross-check,
 * docs/mujoco.md): advance wheel `wheel`'s LMD18200 and motor current by h_s seconds with the pins
 * *input held and the motor shaft at motor_speed_radps (the caller's mechanics), exactly as one
 * substep of mnp_step() does, and write the torque the motor delivers at its shaft after its
 * friction and the gear loss: k_t i_mean - tau_c sgn_eps(w) - b w - (1 - eta) |k_t i_mean| sgn_eps(w)
 * (times gear_ratio at the wheel). Updates that wheel's current, driver temperature and flags,
 * averaged terminal voltage, sense output, recorded motor and wheel speed, and the supply, copper
 * and driver terms of the energy ledger; the chassis, contacts and encoders are not touched.
 * Bad input (NULL, NaN, wheel > 3, h_s outside (0, 1] s, duty outside [0, 1], dir/brake other
 * than 0/1, battery outside [0, 100] V) returns an error and changes nothing.
 */
mn_status_t mnp_drive_substep(mnp_plant_t *plant, uint32_t wheel, const mnp_motor_input_t *input,
                              double battery_v, double motor_speed_radps, double h_s,
                              double *shaft_torque_nm);

#endif /* MECANAV_PLANT_H */
