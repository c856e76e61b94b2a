/*
 * firmware/common/fwlink_interim.c - INTERIM framing for the master<->slave link, used only until
 * the core's protocol (core/include/mecanav/protocol.h, owned by core-ctl) lands on main; then
 * fwlink.c adapts that protocol and this file goes away. Frame: COBS(version, type, seq,
 * payload..., CRC-16/CCITT-FALSE big endian) followed by 0x00. Floats as IEEE-754 binary32,
 * integers little endian.
 */
#include <string.h>

#include "fwlink.h"

enum { VERSION = 1, T_SETPOINT = 0x10, T_STATUS = 0x11, T_HOST_CMD = 0x20, T_TELEMETRY = 0x21, HDR = 3, CRC_LEN = 2 };

static uint16_t crc16(const uint8_t *d, uint8_t n)
{
    uint16_t crc = 0xFFFF;
    while (n--) {
        crc ^= (uint16_t)((uint16_t)*d++ << 8);
        for (uint8_t i = 0; i < 8; i++) {
            crc = (crc & 0x8000u) ? (uint16_t)((crc << 1) ^ 0x1021u) : (uint16_t)(crc << 1);
        }
    }
    return crc;
}

static void put_f32(uint8_t *p, mn_real_t v)
{
    float f = (float)v;
    memcpy(p, &f, 4);
}

static mn_real_t get_f32(const uint8_t *p)
{
    float f;
    memcpy(&f, p, 4);
    return (mn_real_t)f;
}

static void put_i32(uint8_t *p, int32_t v)
{
    uint32_t u = (uint32_t)v;
    for (uint8_t i = 0; i < 4; i++) {
        p[i] = (uint8_t)(u >> (8 * i));
    }
}

static int32_t get_i32(const uint8_t *p)
{
    uint32_t u = 0;
    for (uint8_t i = 0; i < 4; i++) {
        u |= (uint32_t)p[i] << (8 * i);
    }
    return (int32_t)u;
}

/* COBS-encode raw[0..n) + delimiter into out; return length or 0. */
static uint8_t frame_out(fw_link_rx_t *link, uint8_t type, uint8_t *raw, uint8_t n, uint8_t *out, uint8_t cap)
{
    raw[0] = VERSION;
    raw[1] = type;
    raw[2] = link->tx_seq++;
    uint16_t crc = crc16(raw, n);
    raw[n++] = (uint8_t)(crc >> 8);
    raw[n++] = (uint8_t)crc;
    if ((uint16_t)n + 2u > cap) {
        return 0;
    }
    uint8_t code_at = 0, o = 1, code = 1;
    for (uint8_t i = 0; i < n; i++) {
        if (raw[i] == 0) {
            out[code_at] = code;
            code_at = o++;
            code = 1;
        } else {
            out[o++] = raw[i];
            code++;
        }
    }
    out[code_at] = code;
    out[o++] = 0;
    return o;
}

void fw_link_rx_init(fw_link_rx_t *link) { memset(link, 0, sizeof *link); }

/* Decode a complete COBS frame in link->buf in place; return payload length (after header
 * check), or -1 on error. */
static int16_t frame_in(fw_link_rx_t *link, uint8_t want_type, uint8_t want_len)
{
    uint8_t n = link->len, o = 0, i = 0;
    link->len = 0;
    if (link->overflow || n == 0) {
        link->overflow = false;
        return -1;
    }
    while (i < n) {
        uint8_t code = link->buf[i++];
        if (code == 0 || (uint16_t)i + code - 1u > n) {
            return -1;
        }
        for (uint8_t k = 1; k < code; k++) {
            link->buf[o++] = link->buf[i++];
        }
        if (code < 0xFF && i < n) {
            link->buf[o++] = 0;
        }
    }
    if (o < HDR + CRC_LEN || crc16(link->buf, o) != 0 || link->buf[0] != VERSION) {
        return -1;
    }
    if (link->buf[1] != want_type) {
        return -2;
    }
    if (o - HDR - CRC_LEN != want_len) {
        return -1;
    }
    if ((uint8_t)(link->buf[2] - link->rx_seq) != 1u) {
        link->seq_gaps++;
    }
    link->rx_seq = link->buf[2];
    return want_len;
}

static fw_link_result_t feed(fw_link_rx_t *link, uint8_t byte, uint8_t type, uint8_t len)
{
    if (byte != 0) {
        if (link->len < FW_HOST_MAX_FRAME) {
            link->buf[link->len++] = byte;
        } else {
            link->overflow = true;
        }
        return FW_LINK_NONE;
    }
    if (link->len == 0 && !link->overflow) {
        return FW_LINK_NONE; /* empty frame between delimiters */
    }
    int16_t r = frame_in(link, type, len);
    if (r == -2) {
        return FW_LINK_OTHER;
    }
    if (r < 0) {
        link->errors++;
        return FW_LINK_ERROR;
    }
    return FW_LINK_MSG;
}

enum { SP_LEN = 9, ST_LEN = 25 };

uint8_t fw_link_encode_setpoint(fw_link_rx_t *link, const fw_setpoint_t *m, uint8_t *out, uint8_t cap)
{
    uint8_t raw[HDR + SP_LEN + CRC_LEN];
    put_f32(raw + HDR, m->wheel_radps[0]);
    put_f32(raw + HDR + 4, m->wheel_radps[1]);
    raw[HDR + 8] = m->enable;
    return frame_out(link, T_SETPOINT, raw, HDR + SP_LEN, out, cap);
}

uint8_t fw_link_encode_status(fw_link_rx_t *link, const fw_status_t *m, uint8_t *out, uint8_t cap)
{
    uint8_t raw[HDR + ST_LEN + CRC_LEN];
    for (uint8_t k = 0; k < 2; k++) {
        put_i32(raw + HDR + 4 * k, m->counts[k]);
        put_f32(raw + HDR + 8 + 4 * k, m->wheel_radps[k]);
        put_f32(raw + HDR + 16 + 4 * k, m->duty[k]);
    }
    raw[HDR + 24] = m->faults;
    return frame_out(link, T_STATUS, raw, HDR + ST_LEN, out, cap);
}

fw_link_result_t fw_link_feed_setpoint(fw_link_rx_t *link, uint8_t byte, fw_setpoint_t *m)
{
    fw_link_result_t r = feed(link, byte, T_SETPOINT, SP_LEN);
    if (r == FW_LINK_MSG) {
        m->wheel_radps[0] = get_f32(link->buf + HDR);
        m->wheel_radps[1] = get_f32(link->buf + HDR + 4);
        m->enable = link->buf[HDR + 8];
    }
    return r;
}

fw_link_result_t fw_link_feed_status(fw_link_rx_t *link, uint8_t byte, fw_status_t *m)
{
    fw_link_result_t r = feed(link, byte, T_STATUS, ST_LEN);
    if (r == FW_LINK_MSG) {
        for (uint8_t k = 0; k < 2; k++) {
            m->counts[k] = get_i32(link->buf + HDR + 4 * k);
            m->wheel_radps[k] = get_f32(link->buf + HDR + 8 + 4 * k);
            m->duty[k] = get_f32(link->buf + HDR + 16 + 4 * k);
        }
        m->faults = link->buf[HDR + 24];
    }
    return r;
}

void fw_host_init(fw_host_link_t *link) { fw_link_rx_init(link); }

enum { HC_LEN = 15, TM_LEN = 4 * 15 + 2 * 4 + 4 };

uint8_t fw_link_encode_host_cmd(fw_host_link_t *link, const fw_host_cmd_t *m, uint8_t *out, uint8_t cap)
{
    uint8_t raw[HDR + HC_LEN + CRC_LEN];
    raw[HDR] = m->kind;
    raw[HDR + 1] = m->index;
    raw[HDR + 2] = m->count;
    put_f32(raw + HDR + 3, m->x_m);
    put_f32(raw + HDR + 7, m->y_m);
    put_f32(raw + HDR + 11, m->theta_rad);
    return frame_out(link, T_HOST_CMD, raw, HDR + HC_LEN, out, cap);
}

fw_link_result_t fw_link_feed_host_cmd(fw_host_link_t *link, uint8_t byte, fw_host_cmd_t *m)
{
    fw_link_result_t r = feed(link, byte, T_HOST_CMD, HC_LEN);
    if (r == FW_LINK_MSG) {
        const uint8_t *p = link->buf + HDR;
        m->kind = p[0];
        m->index = p[1];
        m->count = p[2];
        m->x_m = get_f32(p + 3);
        m->y_m = get_f32(p + 7);
        m->theta_rad = get_f32(p + 11);
    }
    return r;
}

static void put_u16(uint8_t *p, uint16_t v)
{
    p[0] = (uint8_t)v;
    p[1] = (uint8_t)(v >> 8);
}

static uint16_t get_u16(const uint8_t *p) { return (uint16_t)(p[0] | (p[1] << 8)); }

uint8_t fw_link_encode_telemetry(fw_host_link_t *link, const fw_telemetry_t *m, uint8_t *out, uint8_t cap)
{
    uint8_t raw[HDR + TM_LEN + CRC_LEN];
    uint8_t *p = raw + HDR;
    const mn_real_t f[15] = {m->x_m, m->y_m, m->theta_rad, m->vx_mps, m->vy_mps, m->omega_radps, m->gyro_radps,
                             m->wheel_sp_radps[0], m->wheel_sp_radps[1], m->wheel_sp_radps[2], m->wheel_sp_radps[3],
                             m->wheel_radps[0], m->wheel_radps[1], m->wheel_radps[2], m->wheel_radps[3]};
    for (uint8_t i = 0; i < 15; i++) {
        put_f32(p + 4 * i, f[i]);
    }
    p += 60;
    put_u16(p, m->faults);
    put_u16(p + 2, m->overruns);
    put_u16(p + 4, m->loop_us_max);
    put_u16(p + 6, m->gyro_rejects);
    p[8] = m->odom_mode;
    p[9] = m->posctl_mode;
    p[10] = (uint8_t)m->slip_wheel;
    p[11] = m->target_index;
    return frame_out(link, T_TELEMETRY, raw, HDR + TM_LEN, out, cap);
}

fw_link_result_t fw_link_feed_telemetry(fw_host_link_t *link, uint8_t byte, fw_telemetry_t *m)
{
    fw_link_result_t r = feed(link, byte, T_TELEMETRY, TM_LEN);
    if (r == FW_LINK_MSG) {
        const uint8_t *p = link->buf + HDR;
        mn_real_t *f[15] = {&m->x_m, &m->y_m, &m->theta_rad, &m->vx_mps, &m->vy_mps, &m->omega_radps, &m->gyro_radps,
                            &m->wheel_sp_radps[0], &m->wheel_sp_radps[1], &m->wheel_sp_radps[2], &m->wheel_sp_radps[3],
                            &m->wheel_radps[0], &m->wheel_radps[1], &m->wheel_radps[2], &m->wheel_radps[3]};
        for (uint8_t i = 0; i < 15; i++) {
            *f[i] = get_f32(p + 4 * i);
        }
        p += 60;
        m->faults = get_u16(p);
        m->overruns = get_u16(p + 2);
        m->loop_us_max = get_u16(p + 4);
        m->gyro_rejects = get_u16(p + 6);
        m->odom_mode = p[8];
        m->posctl_mode = p[9];
        m->slip_wheel = (int8_t)p[10];
        m->target_index = p[11];
    }
    return r;
}
