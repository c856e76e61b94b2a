/*
 * plant_params.c - the parameter table of the plant: keys, units, allowed ranges, defaults and
 * where each default comes from. This table is the one place that knows the keys; the Python
 * robot loader (python/mecanav/robot.py) reads it through the binding.
 *
 * Sources: [PAPER] the paper's hardware; [REF] the reference robot chosen for this project
 * (docs/plant.md "Reference hardware"); [RE40] maxon RE 40 catalogue, 24 V winding 148867;
 * [GP42] maxon GP 42 C planetary gearhead class; [LMD] TI/National LMD18200 datasheet;
 * [ADX] Analog Devices ADXRS450 datasheet; "*" marks an assumption the paper does not give.
 */
#include "mecanav/plant.h"

#include <math.h>
#include <stddef.h>
#include <string.h>

#define PI_4 0.78539816339744830962

mn_status_t mnp_params_default(mnp_params_t *p)
{
    if (p == NULL) {
        return MN_ERR_NULL;
    }
    memset(p, 0, sizeof *p);
    /* chassis [REF]* */
    p->mass_kg = 20.0;
    p->yaw_inertia_kgm2 = 1.3;
    p->lx_m = 0.22;
    p->ly_m = 0.25;
    p->cg_height_m = 0.12;
    p->wheel_radius_m = 0.0762;          /* 152 mm mecanum wheel */
    p->wheel_inertia_kgm2 = 3.0e-3;      /* * ~0.8 kg wheel, mass near the rim: ~0.65 m r^2 */
    p->roller_angle_rad[0] = -PI_4;      /* X pattern seen from above (kinematics.h) */
    p->roller_angle_rad[1] = PI_4;
    p->roller_angle_rad[2] = PI_4;
    p->roller_angle_rad[3] = -PI_4;
    p->rolling_resistance = 0.02;
    p->floor_mu = 0.7;
    /* motor [RE40] */
    p->motor_resistance_ohm = 0.299;
    p->motor_inductance_h = 0.082e-3;
    p->motor_kt_nm_per_a = 30.2e-3;
    p->motor_kv_rpm_per_v = 317.0;
    p->motor_rotor_inertia_kgm2 = 142e-7; /* 142 g cm^2 */
    p->motor_no_load_current_a = 0.137;
    p->motor_no_load_speed_rpm = 7580.0;
    p->motor_viscous_share = 0.5;        /* * split of the no-load loss torque */
    /* gearhead [REF]* [GP42] */
    p->gear_ratio = 15.0;
    p->gear_efficiency = 0.81;
    p->gear_inertia_kgm2 = 0.9e-7;       /* * order of a GP 42 C stage input (~0.9 g cm^2) */
    /* driver [LMD] [PAPER] */
    p->driver_switch_resistance_ohm = 0.3;
    p->driver_current_limit_a = 6.0;     /* peak output rating (the chip trips near 10 A) */
    p->driver_supply_v = 24.0;
    p->driver_sense_a_per_a = 377e-6;
    p->driver_thermal_resistance_k_per_w = 5.0; /* * TO-220 theta_jc 1 K/W + pad + a small heatsink */
    p->driver_thermal_time_constant_s = 60.0;   /* * heatsink thermal mass */
    p->driver_ambient_c = 25.0;
    p->driver_warning_c = 145.0;                /* thermal flag */
    p->driver_shutdown_c = 170.0;
    p->driver_shutdown_hysteresis_k = 20.0;     /* * */
    /* encoder [PAPER] */
    p->encoder_cpr = 512;
    /* gyro [ADX] */
    p->gyro_noise_density_dps_rthz = 0.015;
    p->gyro_bias_sigma_dps = 0.2;        /* * part-to-part null after start-up */
    p->gyro_bias_drift_dps_rts = 5e-4;   /* * order of the 16 deg/h in-run stability */
    p->gyro_lsb_per_dps = 80.0;
    p->gyro_range_dps = 300.0;
    p->gyro_bandwidth_hz = 77.5;
    /* accelerometer * (not on the paper's robot: off by default) */
    p->accel_enabled = 0;
    p->accel_noise_density_mps2_rthz = 2.45e-4; /* ADXL355: 25 ug/sqrt(Hz) */
    p->accel_bias_sigma_mps2 = 0.245; /* ADXL355: 0 g offset +-25 mg */
    p->accel_bandwidth_hz = 250.0; /* ADXL355 at 1 kHz output data rate: filter corner ODR / 4 */
    p->accel_range_mps2 = 19.6133; /* ADXL355 +-2 g range */
    /* spread [REF]* */
    p->spread_wheel_radius = 0.005;
    p->spread_motor_constants = 0.05;
    p->spread_friction = 0.10;
    /* integration (docs/plant.md, "Integration") */
    p->substep_s = 50e-6;
    p->slip_eps_mps = 0.01;
    p->friction_eps_radps = 1.0;
    p->record_edges = 1;
    return MN_OK;
}

#define REAL(k, f, u, lo, hi, src) {k, u, src, lo, hi, (uint32_t)offsetof(mnp_params_t, f), MNP_PARAM_REAL}
#define UINT(k, f, u, lo, hi, src) {k, u, src, lo, hi, (uint32_t)offsetof(mnp_params_t, f), MNP_PARAM_UINT}
#define ROLLER(k, i) {k, "rad", "X pattern (kinematics.h)", -1.5, 1.5, \
    (uint32_t)(offsetof(mnp_params_t, roller_angle_rad) + (i) * sizeof(double)), MNP_PARAM_REAL}

static const mnp_param_desc_t k_table[] = {
    REAL("robot.mass_kg", mass_kg, "kg", 0.1, 1000.0, "reference robot*"),
    REAL("robot.yaw_inertia_kgm2", yaw_inertia_kgm2, "kg m^2", 1e-4, 1000.0, "reference robot*"),
    REAL("robot.lx_m", lx_m, "m", 0.01, 5.0, "reference robot*"),
    REAL("robot.ly_m", ly_m, "m", 0.01, 5.0, "reference robot*"),
    REAL("robot.cg_height_m", cg_height_m, "m", 0.0, 5.0, "reference robot*"),
    REAL("robot.wheel_radius_m", wheel_radius_m, "m", 0.005, 1.0, "reference robot* (152 mm wheel)"),
    REAL("robot.wheel_inertia_kgm2", wheel_inertia_kgm2, "kg m^2", 0.0, 10.0, "* 0.8 kg wheel"),
    ROLLER("robot.roller_angle_fl_rad", 0),
    ROLLER("robot.roller_angle_fr_rad", 1),
    ROLLER("robot.roller_angle_rl_rad", 2),
    ROLLER("robot.roller_angle_rr_rad", 3),
    REAL("robot.rolling_resistance", rolling_resistance, "1", 0.0, 1.0, "reference robot*"),
    REAL("robot.floor_mu", floor_mu, "1", 0.0, 3.0, "reference robot*"),
    REAL("motor.resistance_ohm", motor_resistance_ohm, "ohm", 1e-3, 100.0, "RE 40 148867"),
    REAL("motor.inductance_h", motor_inductance_h, "H", 1e-7, 1.0, "RE 40 148867"),
    REAL("motor.kt_nm_per_a", motor_kt_nm_per_a, "N m/A", 1e-4, 10.0, "RE 40 148867"),
    REAL("motor.kv_rpm_per_v", motor_kv_rpm_per_v, "rpm/V", 1.0, 1e5, "RE 40 148867"),
    REAL("motor.rotor_inertia_kgm2", motor_rotor_inertia_kgm2, "kg m^2", 1e-9, 1.0, "RE 40 148867"),
    REAL("motor.no_load_current_a", motor_no_load_current_a, "A", 0.0, 100.0, "RE 40 148867"),
    REAL("motor.no_load_speed_rpm", motor_no_load_speed_rpm, "rpm", 1.0, 1e6, "RE 40 148867"),
    REAL("motor.viscous_share", motor_viscous_share, "1", 0.0, 1.0, "*"),
    REAL("gear.ratio", gear_ratio, "1", 1.0, 1000.0, "reference robot* (GP 42 C class)"),
    REAL("gear.efficiency", gear_efficiency, "1", 0.1, 1.0, "reference robot* (GP 42 C class)"),
    REAL("gear.inertia_kgm2", gear_inertia_kgm2, "kg m^2", 0.0, 1.0, "* GP 42 C order"),
    REAL("driver.switch_resistance_ohm", driver_switch_resistance_ohm, "ohm", 0.0, 10.0, "LMD18200"),
    REAL("driver.current_limit_a", driver_current_limit_a, "A", 0.01, 100.0, "LMD18200 peak rating"),
    REAL("driver.supply_v", driver_supply_v, "V", 0.0, 100.0, "paper (24 V battery)"),
    REAL("driver.sense_a_per_a", driver_sense_a_per_a, "A/A", 0.0, 1.0, "LMD18200"),
    REAL("driver.thermal_resistance_k_per_w", driver_thermal_resistance_k_per_w, "K/W", 0.01, 200.0, "* with heatsink"),
    REAL("driver.thermal_time_constant_s", driver_thermal_time_constant_s, "s", 0.01, 1e5, "*"),
    REAL("driver.ambient_c", driver_ambient_c, "degC", -40.0, 100.0, "*"),
    REAL("driver.warning_c", driver_warning_c, "degC", 0.0, 300.0, "LMD18200 thermal flag"),
    REAL("driver.shutdown_c", driver_shutdown_c, "degC", 0.0, 300.0, "LMD18200 thermal shutdown"),
    REAL("driver.shutdown_hysteresis_k", driver_shutdown_hysteresis_k, "K", 0.0, 100.0, "*"),
    UINT("encoder.cpr", encoder_cpr, "1/turn", 1.0, 1000000.0, "paper (512-line encoder)"),
    REAL("gyro.noise_density_dps_rthz", gyro_noise_density_dps_rthz, "deg/s/sqrt(Hz)", 0.0, 10.0, "ADXRS450"),
    REAL("gyro.bias_sigma_dps", gyro_bias_sigma_dps, "deg/s", 0.0, 100.0, "*"),
    REAL("gyro.bias_drift_dps_rts", gyro_bias_drift_dps_rts, "deg/s/sqrt(s)", 0.0, 10.0, "*"),
    REAL("gyro.lsb_per_dps", gyro_lsb_per_dps, "LSB/(deg/s)", 1.0, 1000.0, "ADXRS450"),
    REAL("gyro.range_dps", gyro_range_dps, "deg/s", 1.0, 400.0, "ADXRS450"),
    REAL("gyro.bandwidth_hz", gyro_bandwidth_hz, "Hz", 1.0, 10000.0, "ADXRS450"),
    UINT("accel.enabled", accel_enabled, "1", 0.0, 1.0, "*"),
    REAL("accel.noise_density_mps2_rthz", accel_noise_density_mps2_rthz, "m/s^2/sqrt(Hz)", 0.0, 10.0, "ADXL355"),
    REAL("accel.bias_sigma_mps2", accel_bias_sigma_mps2, "m/s^2", 0.0, 10.0, "ADXL355"),
    REAL("accel.bandwidth_hz", accel_bandwidth_hz, "Hz", 1.0, 10000.0, "ADXL355"),
    REAL("accel.range_mps2", accel_range_mps2, "m/s^2", 1.0, 1000.0, "ADXL355"),
    REAL("spread.wheel_radius", spread_wheel_radius, "1", 0.0, 0.2, "reference robot*"),
    REAL("spread.motor_constants", spread_motor_constants, "1", 0.0, 0.5, "reference robot*"),
    REAL("spread.friction", spread_friction, "1", 0.0, 0.9, "reference robot*"),
    REAL("sim.substep_s", substep_s, "s", 1e-7, 2e-4, "docs/plant.md"),
    REAL("sim.slip_eps_mps", slip_eps_mps, "m/s", 1e-4, 1.0, "docs/plant.md"),
    REAL("sim.friction_eps_radps", friction_eps_radps, "rad/s", 1e-3, 100.0, "docs/plant.md"),
    UINT("sim.record_edges", record_edges, "1", 0.0, 1.0, "1 for PIL; 0 saves time in SIL"),
};

#define TABLE_N ((uint32_t)(sizeof k_table / sizeof k_table[0]))

uint32_t mnp_param_count(void)
{
    return TABLE_N;
}

const mnp_param_desc_t *mnp_param_desc(uint32_t index)
{
    return index < TABLE_N ? &k_table[index] : NULL;
}

mn_status_t mnp_param_find(const char *key, uint32_t *index)
{
    if (key == NULL || index == NULL) {
        return MN_ERR_NULL;
    }
    for (uint32_t i = 0; i < TABLE_N; ++i) {
        if (strcmp(k_table[i].key, key) == 0) {
            *index = i;
            return MN_OK;
        }
    }
    return MN_ERR_RANGE;
}

static mn_status_t check_value(const mnp_param_desc_t *d, double v)
{
    if (!isfinite(v)) {
        return MN_ERR_NONFINITE;
    }
    if (!(v >= d->min && v <= d->max)) {
        return MN_ERR_RANGE;
    }
    if (d->kind == MNP_PARAM_UINT && v != floor(v)) {
        return MN_ERR_RANGE;
    }
    return MN_OK;
}

mn_status_t mnp_param_set(mnp_params_t *p, uint32_t index, double value)
{
    if (p == NULL) {
        return MN_ERR_NULL;
    }
    if (index >= TABLE_N) {
        return MN_ERR_RANGE;
    }
    const mnp_param_desc_t *d = &k_table[index];
    mn_status_t st = check_value(d, value);
    if (st != MN_OK) {
        return st;
    }
    unsigned char *base = (unsigned char *)p + d->offset;
    if (d->kind == MNP_PARAM_UINT) {
        uint32_t u = (uint32_t)value;
        memcpy(base, &u, sizeof u);
    } else {
        memcpy(base, &value, sizeof value);
    }
    return MN_OK;
}

mn_status_t mnp_param_get(const mnp_params_t *p, uint32_t index, double *value)
{
    if (p == NULL || value == NULL) {
        return MN_ERR_NULL;
    }
    if (index >= TABLE_N) {
        return MN_ERR_RANGE;
    }
    const mnp_param_desc_t *d = &k_table[index];
    const unsigned char *base = (const unsigned char *)p + d->offset;
    if (d->kind == MNP_PARAM_UINT) {
        uint32_t u;
        memcpy(&u, base, sizeof u);
        *value = (double)u;
    } else {
        memcpy(value, base, sizeof *value);
    }
    return MN_OK;
}

mn_status_t mnp_params_check(const mnp_params_t *p, uint32_t *bad_index)
{
    if (p == NULL) {
        return MN_ERR_NULL;
    }
    for (uint32_t i = 0; i < TABLE_N; ++i) {
        double v;
        (void)mnp_param_get(p, i, &v);
        mn_status_t st = check_value(&k_table[i], v);
        if (st != MN_OK) {
            if (bad_index != NULL) {
                *bad_index = i;
            }
            return st;
        }
    }
    /* cross-checks: the thermal levels must be ordered so that shutdown can end */
    uint32_t k = 0;
    if (!(p->driver_shutdown_c - p->driver_shutdown_hysteresis_k > p->driver_ambient_c)) {
        (void)mnp_param_find("driver.shutdown_hysteresis_k", &k);
        if (bad_index != NULL) {
            *bad_index = k;
        }
        return MN_ERR_RANGE;
    }
    if (!(p->driver_warning_c <= p->driver_shutdown_c)) {
        (void)mnp_param_find("driver.warning_c", &k);
        if (bad_index != NULL) {
            *bad_index = k;
        }
        return MN_ERR_RANGE;
    }
    return MN_OK;
}
