/* pil_config.c - see pil_config.h. */
#include "pil_config.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

void pil_config_default(pil_config_t *c)
{
    memset(c, 0, sizeof(*c));
    c->duration_s = 5.0;
    c->plant_dt_s = 0.0005;
    c->quantum_cycles = 160;
    c->batch_cycles = 32;
    c->seed = 1;
    c->battery_v = 24.0;
    c->truth_period_s = 0.01;
    c->silence_slave = -1;
    c->silence_t_s = -1.0;
    c->corrupt_link = -1;
    c->corrupt_t_s = -1.0;
    c->freeze_wheel = -1;
    c->freeze_t_s = -1.0;
    c->gyro_drop_t_s = -1.0;
}

static int set_str(char *dst, const char *v)
{
    if (strlen(v) >= PIL_PATH_MAX) {
        return -1;
    }
    strcpy(dst, v);
    return 0;
}

static int set_num(double *dst, const char *v)
{
    char *end;
    errno = 0;
    double x = strtod(v, &end);
    /* strtod accepts "nan" and "inf": no setting here means anything with them (a NaN fault time
     * compared false with every clock and armed a fault that never fired) */
    if (end == v || *end != '\0' || errno != 0 || !isfinite(x)) {
        return -1;
    }
    *dst = x;
    return 0;
}

static int set_int(int *dst, const char *v)
{
    double x;
    if (set_num(&x, v) != 0 || x != (double)(int)x) {
        return -1;
    }
    *dst = (int)x;
    return 0;
}

int pil_config_set(pil_config_t *c, const char *key, const char *v)
{
    int i;
    double d;
    if (!strcmp(key, "master.elf")) return set_str(c->master_elf, v);
    if (!strcmp(key, "slave0.elf")) return set_str(c->slave_elf[0], v);
    if (!strcmp(key, "slave1.elf")) return set_str(c->slave_elf[1], v);
    if (!strcmp(key, "duration_s")) return set_num(&c->duration_s, v);
    if (!strcmp(key, "plant_dt_s")) return set_num(&c->plant_dt_s, v);
    if (!strcmp(key, "quantum_cycles")) {
        if (set_int(&i, v) != 0 || i < 1 || i > 16000) return -1;
        c->quantum_cycles = (uint32_t)i;
        return 0;
    }
    if (!strcmp(key, "batch_cycles")) {
        if (set_int(&i, v) != 0 || i < 1 || i > 16000) return -1;
        c->batch_cycles = (uint32_t)i;
        return 0;
    }
    if (!strcmp(key, "seed")) {
        char *end;
        errno = 0;
        unsigned long long s = strtoull(v, &end, 0);
        if (end == v || *end != '\0' || errno != 0) return -1;
        c->seed = s;
        return 0;
    }
    if (!strcmp(key, "plant.params")) return set_str(c->plant_params, v);
    if (!strcmp(key, "plant.floor")) return set_str(c->plant_floor, v);
    if (!strcmp(key, "pose.x_m")) return set_num(&c->pose_x_m, v);
    if (!strcmp(key, "pose.y_m")) return set_num(&c->pose_y_m, v);
    if (!strcmp(key, "pose.theta_rad")) return set_num(&c->pose_theta_rad, v);
    if (!strcmp(key, "battery_v")) return set_num(&c->battery_v, v);
    if (!strcmp(key, "host")) {
        if (!strcmp(v, "none")) c->host = PIL_HOST_NONE;
        else if (!strcmp(v, "pty")) c->host = PIL_HOST_PTY;
        else if (!strcmp(v, "script")) c->host = PIL_HOST_SCRIPT;
        else return -1;
        return 0;
    }
    if (!strcmp(key, "host.script")) return set_str(c->host_script, v);
    if (!strcmp(key, "host.log")) return set_str(c->host_log, v);
    if (!strcmp(key, "host.pty_path_file")) return set_str(c->pty_path_file, v);
    if (!strcmp(key, "realtime")) return set_int(&c->realtime, v);
    if (!strcmp(key, "out.truth")) return set_str(c->truth_csv, v);
    if (!strcmp(key, "truth.period_s")) return set_num(&c->truth_period_s, v);
    if (!strcmp(key, "out.summary")) return set_str(c->summary_json, v);
    if (!strcmp(key, "fault.silence_slave")) return set_int(&c->silence_slave, v);
    if (!strcmp(key, "fault.silence_t_s")) return set_num(&c->silence_t_s, v);
    if (!strcmp(key, "fault.silence_dir")) {
        if (!strcmp(v, "both")) c->silence_dir = 0;
        else if (!strcmp(v, "to_master")) c->silence_dir = 1;
        else if (!strcmp(v, "to_slave")) c->silence_dir = 2;
        else return -1;
        return 0;
    }
    if (!strcmp(key, "fault.corrupt_link")) {
        if (!strcmp(v, "host")) { c->corrupt_link = 2; return 0; }
        return set_int(&c->corrupt_link, v);
    }
    if (!strcmp(key, "fault.corrupt_rate")) {
        if (set_num(&d, v) != 0 || d < 0 || d > 1) return -1;
        c->corrupt_rate = d;
        return 0;
    }
    if (!strcmp(key, "fault.corrupt_t_s")) return set_num(&c->corrupt_t_s, v);
    if (!strcmp(key, "fault.freeze_wheel")) return set_int(&c->freeze_wheel, v);
    if (!strcmp(key, "fault.freeze_t_s")) return set_num(&c->freeze_t_s, v);
    if (!strcmp(key, "fault.gyro_drop_t_s")) return set_num(&c->gyro_drop_t_s, v);
    if (!strcmp(key, "gyro.bad_parity_every")) {
        if (set_num(&d, v) != 0 || d < 0 || d != (double)(uint32_t)d) return -1;
        c->gyro_bad_parity_every = (uint32_t)d;
        return 0;
    }
    if (!strcmp(key, "verbose")) return set_int(&c->verbose, v);
    if (!strncmp(key, "dump.", 5)) {
        int chip = !strcmp(key + 5, "master") ? 0 : !strcmp(key + 5, "slave0") ? 1 : !strcmp(key + 5, "slave1") ? 2 : -1;
        unsigned long addr, len;
        char extra;
        if (chip < 0) return -2;
        if (c->dump_count[chip] >= 4 || sscanf(v, "%li:%li%c", (long *)&addr, (long *)&len, &extra) != 2 ||
            len == 0 || len > 4096 || addr > 0xFFFF) {
            return -1;
        }
        c->dump[chip][c->dump_count[chip]].addr = (uint32_t)addr;
        c->dump[chip][c->dump_count[chip]].len = (uint32_t)len;
        c->dump_count[chip]++;
        return 0;
    }
    return -2;
}

const char *pil_config_allowed(const char *key)
{
    static const struct { const char *key, *allowed; } table[] = {
        {"quantum_cycles", "an integer 1..16000"},
        {"batch_cycles", "an integer 1..16000"},
        {"seed", "an unsigned integer"},
        {"host", "none, pty or script"},
        {"realtime", "an integer (0 = off)"},
        {"verbose", "an integer (0 = off)"},
        {"fault.silence_slave", "an integer: 0, 1 (-1 = none)"},
        {"fault.silence_dir", "both, to_master or to_slave"},
        {"fault.corrupt_link", "0, 1 or host (-1 = none)"},
        {"fault.corrupt_rate", "a probability per byte 0..1"},
        {"fault.freeze_wheel", "an integer: 0..3 (-1 = none)"},
        {"gyro.bad_parity_every", "an integer 0..4294967295 (0 = never)"},
        {"dump.", "ADDR:LEN, address <= 0xFFFF, length 1..4096, at most 4 per chip"},
    };
    for (size_t i = 0; i < sizeof table / sizeof table[0]; i++) {
        const size_t n = strlen(table[i].key);
        if (!strncmp(key, table[i].key, n) && (table[i].key[n - 1] == '.' || key[n] == '\0')) {
            return table[i].allowed;
        }
    }
    if (!strncmp(key, "fault.", 6) && strlen(key) > 4 && !strcmp(key + strlen(key) - 4, "_t_s")) {
        return "a finite time in s (< 0 = never)";
    }
    if (strstr(key, ".elf") || strstr(key, "plant.") || strstr(key, "host.") || strstr(key, "out.")) {
        return "a path shorter than 512 bytes";
    }
    return "a finite number";
}

static char *trim(char *s)
{
    while (*s == ' ' || *s == '\t') s++;
    char *e = s + strlen(s);
    while (e > s && (e[-1] == ' ' || e[-1] == '\t' || e[-1] == '\n' || e[-1] == '\r')) *--e = '\0';
    return s;
}

int pil_config_load(pil_config_t *c, const char *path)
{
    FILE *f = fopen(path, "r");
    if (f == NULL) {
        fprintf(stderr, "mecanav-pil: cannot open %s: %s\n", path, strerror(errno));
        return -1;
    }
    char line[2048];
    int lineno = 0, rc = 0;
    while (fgets(line, sizeof line, f) != NULL) {
        lineno++;
        char *s = trim(line);
        if (*s == '#' || *s == '\0') continue;
        char *eq = strchr(s, '=');
        if (eq == NULL) {
            fprintf(stderr, "%s:%d: expected key = value\n", path, lineno);
            rc = -1;
            continue;
        }
        *eq = '\0';
        char *key = trim(s), *val = trim(eq + 1);
        int r = pil_config_set(c, key, val);
        if (r == -2) {
            fprintf(stderr, "%s:%d: unknown key '%s'\n", path, lineno, key);
            rc = -1;
        } else if (r != 0) {
            fprintf(stderr, "%s:%d: bad value '%s' for '%s' (allowed: %s)\n", path, lineno, val, key,
                    pil_config_allowed(key));
            rc = -1;
        }
    }
    fclose(f);
    return rc;
}
