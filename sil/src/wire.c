/*
 * wire.c - the SIL's master<->slave frames (sil_wire.h).
 *
 * Until the core's wire protocol (core/include/mecanav/protocol.h) is used here, the frames are
 * laid out as that protocol specifies them: version, type, sequence, little-endian payload,
 * CRC-16/CCITT-FALSE, COBS-encoded, 0x00 delimiter. Only the length matters for the timing.
 */
#include <string.h>

#include "sil_wire.h"

enum { WIRE_VERSION = 1, TYPE_SETPOINT = 0x10, TYPE_STATUS = 0x11, RAW_MAX = 48 };

static uint16_t crc16_ccitt(const uint8_t *p, uint16_t n)
{
    uint16_t crc = 0xFFFF;
    for (uint16_t i = 0; i < n; i++) {
        crc ^= (uint16_t)(p[i] << 8);
        for (int b = 0; b < 8; b++) {
            crc = (crc & 0x8000) ? (uint16_t)((crc << 1) ^ 0x1021) : (uint16_t)(crc << 1);
        }
    }
    return crc;
}

static void put_f32(uint8_t *p, double v)
{
    float f = (float)v;
    uint32_t u;
    memcpy(&u, &f, 4);
    for (int i = 0; i < 4; i++) {
        p[i] = (uint8_t)(u >> (8 * i));
    }
}

static double get_f32(const uint8_t *p)
{
    uint32_t u = 0;
    for (int i = 0; i < 4; i++) {
        u |= (uint32_t)p[i] << (8 * i);
    }
    float f;
    memcpy(&f, &u, 4);
    return (double)f;
}

static void put_i32(uint8_t *p, int32_t v)
{
    uint32_t u = (uint32_t)v;
    for (int i = 0; i < 4; i++) {
        p[i] = (uint8_t)(u >> (8 * i));
    }
}

static int32_t get_i32(const uint8_t *p)
{
    uint32_t u = 0;
    for (int i = 0; i < 4; i++) {
        u |= (uint32_t)p[i] << (8 * i);
    }
    return (int32_t)u;
}

/* raw (n bytes) + CRC -> COBS + delimiter into buf. */
static mn_status_t frame(uint8_t *raw, uint16_t n, uint8_t *buf, uint16_t cap, uint16_t *len)
{
    uint16_t crc = crc16_ccitt(raw, n);
    raw[n++] = (uint8_t)(crc >> 8);
    raw[n++] = (uint8_t)crc;
    if ((uint32_t)n + n / 254u + 2u > cap) {
        return MN_ERR_OVERFLOW;
    }
    uint16_t out = 1, code_at = 0;
    uint8_t code = 1;
    for (uint16_t i = 0; i < n; i++) {
        if (raw[i] == 0) {
            buf[code_at] = code;
            code_at = out++;
            code = 1;
        } else {
            buf[out++] = raw[i];
            if (++code == 0xFF) {
                buf[code_at] = code;
                code_at = out++;
                code = 1;
            }
        }
    }
    buf[code_at] = code;
    buf[out++] = 0x00;
    *len = out;
    return MN_OK;
}

/* COBS-decode buf (delimiter included) into raw, check the CRC; *n = bytes without CRC. */
static mn_status_t unframe(const uint8_t *buf, uint16_t len, uint8_t *raw, uint16_t *n)
{
    if (len < 2 || buf[len - 1] != 0) {
        return MN_ERR_FRAME;
    }
    uint16_t i = 0, o = 0, end = (uint16_t)(len - 1);
    while (i < end) {
        uint8_t code = buf[i++];
        if (code == 0 || i + code - 1 > end) {
            return MN_ERR_FRAME;
        }
        for (uint8_t k = 1; k < code; k++) {
            if (o >= RAW_MAX) {
                return MN_ERR_FRAME;
            }
            raw[o++] = buf[i++];
        }
        if (code != 0xFF && i < end) {
            if (o >= RAW_MAX) {
                return MN_ERR_FRAME;
            }
            raw[o++] = 0;
        }
    }
    if (o < 5) {
        return MN_ERR_FRAME;
    }
    uint16_t crc = crc16_ccitt(raw, (uint16_t)(o - 2));
    if (raw[o - 2] != (uint8_t)(crc >> 8) || raw[o - 1] != (uint8_t)crc) {
        return MN_ERR_CRC;
    }
    *n = (uint16_t)(o - 2);
    return MN_OK;
}

mn_status_t mns_wire_encode_setpoint(const mns_msg_setpoint_t *m, uint8_t *buf, uint16_t cap, uint16_t *len)
{
    if (m == NULL || buf == NULL || len == NULL) {
        return MN_ERR_NULL;
    }
    uint8_t raw[RAW_MAX];
    raw[0] = WIRE_VERSION;
    raw[1] = TYPE_SETPOINT;
    raw[2] = m->seq;
    raw[3] = m->cmd_mode;
    put_f32(raw + 4, m->value[0]);
    put_f32(raw + 8, m->value[1]);
    return frame(raw, 12, buf, cap, len);
}

mn_status_t mns_wire_decode_setpoint(const uint8_t *buf, uint16_t len, mns_msg_setpoint_t *m)
{
    uint8_t raw[RAW_MAX];
    uint16_t n;
    if (buf == NULL || m == NULL) {
        return MN_ERR_NULL;
    }
    mn_status_t st = unframe(buf, len, raw, &n);
    if (st != MN_OK) {
        return st;
    }
    if (n != 12 || raw[0] != WIRE_VERSION || raw[1] != TYPE_SETPOINT || raw[3] > MNS_CMD_BRAKE) {
        return MN_ERR_FRAME;
    }
    m->seq = raw[2];
    m->cmd_mode = raw[3];
    m->value[0] = get_f32(raw + 4);
    m->value[1] = get_f32(raw + 8);
    return MN_OK;
}

mn_status_t mns_wire_encode_status(const mns_msg_status_t *m, uint8_t *buf, uint16_t cap, uint16_t *len)
{
    if (m == NULL || buf == NULL || len == NULL) {
        return MN_ERR_NULL;
    }
    uint8_t raw[RAW_MAX];
    raw[0] = WIRE_VERSION;
    raw[1] = TYPE_STATUS;
    raw[2] = m->seq;
    put_i32(raw + 3, m->counts[0]);
    put_i32(raw + 7, m->counts[1]);
    put_f32(raw + 11, m->meas_radps[0]);
    put_f32(raw + 15, m->meas_radps[1]);
    put_f32(raw + 19, m->duty[0]);
    put_f32(raw + 23, m->duty[1]);
    return frame(raw, 27, buf, cap, len);
}

mn_status_t mns_wire_decode_status(const uint8_t *buf, uint16_t len, mns_msg_status_t *m)
{
    uint8_t raw[RAW_MAX];
    uint16_t n;
    if (buf == NULL || m == NULL) {
        return MN_ERR_NULL;
    }
    mn_status_t st = unframe(buf, len, raw, &n);
    if (st != MN_OK) {
        return st;
    }
    if (n != 27 || raw[0] != WIRE_VERSION || raw[1] != TYPE_STATUS) {
        return MN_ERR_FRAME;
    }
    m->seq = raw[2];
    m->counts[0] = get_i32(raw + 3);
    m->counts[1] = get_i32(raw + 7);
    m->meas_radps[0] = get_f32(raw + 11);
    m->meas_radps[1] = get_f32(raw + 15);
    m->duty[0] = get_f32(raw + 19);
    m->duty[1] = get_f32(raw + 23);
    return MN_OK;
}
