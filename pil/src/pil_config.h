/*
 * pil_config.h - the co-simulation's settings, read from a "key = value" file that `mecanav pil`
 * writes from a scenario (or a user writes by hand). Unknown keys are an error.
 */
#ifndef PIL_CONFIG_H
#define PIL_CONFIG_H

#include <stdint.h>

enum { PIL_PATH_MAX = 512 };

typedef enum pil_host_mode { PIL_HOST_NONE = 0, PIL_HOST_PTY, PIL_HOST_SCRIPT } pil_host_mode_t;

typedef struct pil_config {
    char master_elf[PIL_PATH_MAX];
    char slave_elf[2][PIL_PATH_MAX];
    double duration_s;
    double plant_dt_s;
    uint32_t quantum_cycles;
    uint32_t batch_cycles;              /* simavr run_cycle_limit: longest run of instructions
                                           between two returns of avr_run() */
    uint64_t seed;
    char plant_params[PIL_PATH_MAX];    /* raw mnp_params_t written by the Python binding */
    char plant_floor[PIL_PATH_MAX];     /* raw mnp_floor_t */
    double pose_x_m, pose_y_m, pose_theta_rad;
    double battery_v;
    pil_host_mode_t host;
    char host_script[PIL_PATH_MAX];
    char host_log[PIL_PATH_MAX];
    char pty_path_file[PIL_PATH_MAX];   /* the pty's path is also written here */
    int realtime;                       /* pace to wall-clock time (for a human on the pty) */
    char truth_csv[PIL_PATH_MAX];
    double truth_period_s;
    char summary_json[PIL_PATH_MAX];
    /* faults; a time < 0 disables */
    int silence_slave;                  /* 0 / 1, -1 none */
    double silence_t_s;
    int silence_dir;                    /* 0 both, 1 slave->master only, 2 master->slave only */
    int corrupt_link;                   /* 0 / 1 slave link, 2 host link, -1 none */
    double corrupt_rate;
    double corrupt_t_s;
    int freeze_wheel;                   /* 0..3, -1 none */
    double freeze_t_s;
    double gyro_drop_t_s;
    uint32_t gyro_bad_parity_every;
    int verbose;
    /* RAM ranges read at the end of the run into the summary (e.g. the firmware's diagnostic
     * structs, located by symbol by the caller): data-space address and length per chip */
    struct { uint32_t addr, len; } dump[3][4];
    uint32_t dump_count[3];
} pil_config_t;

void pil_config_default(pil_config_t *c);
/* 0 on success; on error prints "file:line: message" to stderr. */
int pil_config_load(pil_config_t *c, const char *path);
/* What a key accepts, for error messages ("an integer 1..16000", ...). */
const char *pil_config_allowed(const char *key);
/* Apply one "key=value" (command-line override). 0 on success, -1 bad value (none accepts NaN or
 * infinity), -2 unknown key. */
int pil_config_set(pil_config_t *c, const char *key, const char *value);

#endif
