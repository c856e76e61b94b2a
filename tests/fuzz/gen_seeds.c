/*
 * Writes the seed inputs of the protocol fuzzer: one encoded frame of every message type, a
 * stream of all of them, and a few hand-made malformed frames. Run by `make fuzz-seeds`
 * (output: tests/fuzz/corpus/protocol/seed-*). The fuzzer adds what it finds beside them.
 */
#include <stdio.h>
#include <string.h>

#include "mecanav/protocol.h"

static void put(const char *dir, const char *name, const uint8_t *b, size_t n)
{
    char path[1024];
    snprintf(path, sizeof path, "%s/seed-%s", dir, name);
    FILE *f = fopen(path, "wb");
    if (f == NULL || fwrite(b, 1, n, f) != n) {
        perror(path);
    }
    if (f) {
        fclose(f);
    }
}

int main(int argc, char **argv)
{
    const char *dir = argc > 1 ? argv[1] : ".";
    static const struct { uint8_t type; const char *name; } types[] = {
        {MN_MSG_SLAVE_SETPOINT, "setpoint"}, {MN_MSG_SLAVE_STATUS, "status"},
        {MN_MSG_HOST_SET_GOAL, "goal"},     {MN_MSG_HOST_SET_WAYPOINTS, "waypoints"},
        {MN_MSG_HOST_START, "start"},       {MN_MSG_HOST_STOP, "stop"},
        {MN_MSG_HOST_SET_TELEMETRY, "telemetry-cfg"}, {MN_MSG_MASTER_ACK, "ack"},
        {MN_MSG_MASTER_TELEMETRY, "telemetry"}, {MN_MSG_MASTER_REFERENCE, "reference"},
        {MN_MSG_HOST_SET_LIMITS, "set_limits"}, {MN_MSG_SLAVE_SETPOINT_Q, "setpoint_q"}};
    uint8_t stream[4096];
    size_t slen = 0;
    for (size_t k = 0; k < sizeof types / sizeof types[0]; ++k) {
        mn_proto_msg_t m;
        memset(&m, 0, sizeof m);
        m.type = types[k].type;
        m.seq = (uint8_t)(k * 3);
        m.u.waypoints.count = 3; /* only read for set-waypoints */
        m.u.waypoints.wp[1].x_m = 1.5;
        m.u.waypoints.wp[2].theta_rad = -0.5;
        if (m.type == MN_MSG_SLAVE_SETPOINT) {
            m.u.setpoint.w_radps[0] = 12.5;
            m.u.setpoint.flags = MN_SETPOINT_ENABLE;
        }
        if (m.type == MN_MSG_SLAVE_SETPOINT_Q) {
            m.u.setpoint_q.w_q8radps[0] = 3200;   /* 12.5 rad/s */
            m.u.setpoint_q.w_q8radps[1] = -32768; /* -128 rad/s: the int16 edge */
            m.u.setpoint_q.flags = MN_SETPOINT_ENABLE | MN_SETPOINT_RESET_PID;
        }
        if (m.type == MN_MSG_SLAVE_STATUS) {
            m.u.status.counts[0] = -1000;
            m.u.status.counts[1] = 70000;
            m.u.status.speed_radps[1] = -3.25;
        }
        uint8_t out[MN_PROTO_MAX_ENCODED];
        size_t n = 0;
        if (mn_proto_encode(&m, out, sizeof out, &n) != MN_OK) {
            return 1;
        }
        put(dir, types[k].name, out, n);
        memcpy(stream + slen, out, n);
        slen += n;
    }
    put(dir, "stream", stream, slen);
    const uint8_t trunc[] = {0x05, 0x01, 0x13, 0x00};
    put(dir, "truncated", trunc, sizeof trunc);
    const uint8_t zeros[] = {0, 0, 0, 0};
    put(dir, "zeros", zeros, sizeof zeros);
    uint8_t longrun[300];
    memset(longrun, 0xFF, sizeof longrun);
    longrun[299] = 0;
    put(dir, "overlong", longrun, sizeof longrun);
    return 0;
}
