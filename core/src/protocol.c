/* protocol.c - COBS + CRC-16/CCITT-FALSE framing and the version-1 messages (mecanav/protocol.h). */
#include "mecanav/protocol.h"

#include <float.h>
#include <stddef.h>
#include <string.h>

#include "mn_math.h"

/* One byte of CRC-16/CCITT-FALSE without a table (the polynomial x^16 + x^12 + x^5 + 1 worked
 * out for a whole byte instead of an 8-step bit loop or a 512-byte table that would land in the
 * ATmega32's RAM). On the AVR the same update is avr-libc's _crc_xmodem_update (XMODEM is this
 * polynomial, unreflected; only the initial value differs, and that is the caller's): ~20 cycles
 * per byte in its hand-written assembly against ~45 for the compiled C. Both are checked by the
 * CRC check value and the frame vectors (tests/c/core/test_protocol.c; the firmware in simavr
 * talks to the host decoder in tests/firmware/fwsim.c). */
#if defined(__AVR__)
#include <util/crc16.h>
#define crc_byte(crc, b) _crc_xmodem_update((crc), (b))
#else
static inline uint16_t crc_byte(uint16_t crc, uint8_t b)
{
    uint8_t x = (uint8_t)((crc >> 8) ^ b);
    x ^= (uint8_t)(x >> 4);
    return (uint16_t)((uint16_t)(crc << 8) ^ (uint16_t)((uint16_t)x << 12) ^ (uint16_t)((uint16_t)x << 5) ^ x);
}
#endif

uint16_t mn_crc16_ccitt(uint16_t crc, const uint8_t *data, size_t n)
{
    if (data == NULL) {
        return crc;
    }
    for (size_t i = 0; i < n; ++i) {
        crc = crc_byte(crc, data[i]);
    }
    return crc;
}

int mn_proto_payload_len(uint8_t type, uint8_t count)
{
    switch (type) {
    case MN_MSG_SLAVE_SETPOINT: return 2 * 4 + 1;
    case MN_MSG_SLAVE_STATUS: return 2 * 4 + 2 * 4 + 2 * 4 + 1 + 1;
    case MN_MSG_HOST_SET_GOAL: return 12;
    case MN_MSG_HOST_SET_WAYPOINTS: return 1 + 12 * (int)count;
    case MN_MSG_HOST_START: return 1;
    case MN_MSG_HOST_STOP: return 0;
    case MN_MSG_HOST_SET_TELEMETRY: return 2;
    case MN_MSG_HOST_SET_LIMITS: return 16;
    case MN_MSG_MASTER_ACK: return 3;
    case MN_MSG_MASTER_TELEMETRY: return 4 + 12 + 12 + 16 + 16 + 4 + 4;
    case MN_MSG_MASTER_REFERENCE: return 4 + 12;
    default: return -1;
    }
}

/* ---- encoding --------------------------------------------------------------------------- */

/* Encoding in three tight passes (AVR: ~2.5x fewer cycles than stuffing byte by byte through a
 * writer that also ran the CRC): the unstuffed frame (header, payload) is written at out + 1, the
 * CRC runs over it in one loop and is appended, then COBS stuffs it in place. In-place stuffing
 * is exact because every frame is shorter than 254 bytes (checked below): no block reaches 254
 * data bytes, so a code byte only ever replaces a zero (or goes to out[0]) and nothing moves. */
typedef struct {
    uint8_t *p; /* next byte of the unstuffed frame */
} byte_writer_t;

_Static_assert(MN_PROTO_MAX_FRAME <= 253, "frames must stay below 254 bytes for in-place COBS");
_Static_assert(MN_PROTO_SETPOINT_ENCODED == MN_PROTO_HEADER_LEN + 9 + MN_PROTO_CRC_LEN + 2, "setpoint frame size");

static void cw_u8(byte_writer_t *w, uint8_t b)
{
    *w->p++ = b;
}

static void cw_u16(byte_writer_t *w, uint16_t v)
{
    w->p[0] = (uint8_t)(v & 0xFFu);
    w->p[1] = (uint8_t)(v >> 8);
    w->p += 2;
}

static void cw_u32(byte_writer_t *w, uint32_t v)
{
    uint8_t *q = w->p;
    q[0] = (uint8_t)(v & 0xFFu);
    q[1] = (uint8_t)((v >> 8) & 0xFFu);
    q[2] = (uint8_t)((v >> 16) & 0xFFu);
    q[3] = (uint8_t)(v >> 24);
    w->p = q + 4;
}

static void cw_f32(byte_writer_t *w, mn_real_t x)
{
    const float f = (float)x;
    uint32_t v;
    memcpy(&v, &f, sizeof v);
    cw_u32(w, v);
}

/* CRC over out[1 .. end), appended big-endian, then COBS in place; returns the frame length
 * including the 0x00 delimiter. */
static size_t frame_finish(uint8_t *out, uint8_t *end)
{
    uint16_t crc = 0xFFFF;
    for (const uint8_t *q = out + 1; q != end; ++q) {
        crc = crc_byte(crc, *q);
    }
    end[0] = (uint8_t)(crc >> 8);
    end[1] = (uint8_t)(crc & 0xFFu);
    const uint8_t n = (uint8_t)(end + 2 - out); /* stuffed bytes out[0 .. n), n <= 254 */
    uint8_t code_pos = 0, code = 1;
    for (uint8_t i = 1; i < n; ++i) {
        if (out[i] == 0) {
            out[code_pos] = code;
            code_pos = i;
            code = 1;
        } else {
            ++code;
        }
    }
    out[code_pos] = code;
    out[n] = 0;
    return (size_t)n + 1;
}

/* A real that is sent must be finite and fit float32. On the AVR (float) that is one test of the
 * exponent bits per value; the loop is inlined into each caller (AVR: a call per value and the
 * size_t counter cost more than the test itself). */
#if defined(__GNUC__)
#define MN__ALWAYS_INLINE inline __attribute__((always_inline))
#else
#define MN__ALWAYS_INLINE inline
#endif

static MN__ALWAYS_INLINE mn_status_t check_real(mn_real_t x)
{
    if (!mn_is_finite(x)) {
        return MN_ERR_NONFINITE;
    }
#if !MN_REAL_IS_FLOAT
    if (x > (mn_real_t)FLT_MAX || x < -(mn_real_t)FLT_MAX) {
        return MN_ERR_RANGE; /* a double beyond float32 (a finite float always fits) */
    }
#endif
    return MN_OK;
}

static MN__ALWAYS_INLINE mn_status_t check_reals(const mn_real_t *x, uint8_t n)
{
    for (uint8_t i = 0; i < n; ++i) {
        mn_status_t s = check_real(x[i]);
        if (s != MN_OK) {
            return s;
        }
    }
    return MN_OK;
}

static mn_status_t check_pose(const mn_pose2d_t *p)
{
    const mn_real_t v[3] = {p->x_m, p->y_m, p->theta_rad};
    return check_reals(v, 3);
}

static mn_status_t check_msg(const mn_proto_msg_t *m)
{
    switch (m->type) {
    case MN_MSG_SLAVE_SETPOINT: return check_reals(m->u.setpoint.w_radps, 2);
    case MN_MSG_SLAVE_STATUS: {
        mn_status_t s = check_reals(m->u.status.speed_radps, 2);
        return s != MN_OK ? s : check_reals(m->u.status.command, 2);
    }
    case MN_MSG_HOST_SET_GOAL: return check_pose(&m->u.set_goal.goal);
    case MN_MSG_HOST_SET_WAYPOINTS:
        if (m->u.waypoints.count < 1 || m->u.waypoints.count > MN_PROTO_MAX_WAYPOINTS) {
            return MN_ERR_RANGE;
        }
        for (uint8_t i = 0; i < m->u.waypoints.count; ++i) {
            mn_status_t s = check_pose(&m->u.waypoints.wp[i]);
            if (s != MN_OK) {
                return s;
            }
        }
        return MN_OK;
    case MN_MSG_HOST_START:
    case MN_MSG_HOST_STOP:
    case MN_MSG_HOST_SET_TELEMETRY:
    case MN_MSG_MASTER_ACK: return MN_OK;
    case MN_MSG_HOST_SET_LIMITS: {
        const mn_msg_set_limits_t *l = &m->u.limits;
        const mn_real_t v[4] = {l->vmax_mps, l->amax_mps2, l->omega_max_radps, l->alpha_max_radps2};
        return check_reals(v, 4); /* positivity is the receiver's check (mn_posctl_set_config) */
    }
    case MN_MSG_MASTER_TELEMETRY: {
        const mn_msg_telemetry_t *t = &m->u.telemetry;
        mn_status_t s = check_pose(&t->pose);
        const mn_real_t c[3] = {t->chassis.vx_mps, t->chassis.vy_mps, t->chassis.omega_radps};
        if (s == MN_OK) s = check_reals(c, 3);
        if (s == MN_OK) s = check_reals(t->wheel_set_radps, 4);
        if (s == MN_OK) s = check_reals(t->wheel_meas_radps, 4);
        if (s == MN_OK) s = check_real(t->gyro_radps);
        return s;
    }
    case MN_MSG_MASTER_REFERENCE: return check_pose(&m->u.reference.ref);
    default: return MN_ERR_RANGE;
    }
}

static void cw_pose(byte_writer_t *w, const mn_pose2d_t *p)
{
    cw_f32(w, p->x_m);
    cw_f32(w, p->y_m);
    cw_f32(w, p->theta_rad);
}

static void write_setpoint(byte_writer_t *w, const mn_msg_slave_setpoint_t *sp)
{
    cw_f32(w, sp->w_radps[0]);
    cw_f32(w, sp->w_radps[1]);
    cw_u8(w, sp->flags);
}

mn_status_t mn_proto_encode_setpoint(const mn_msg_slave_setpoint_t *sp, uint8_t seq, uint8_t *out, size_t cap,
                                     size_t *out_len)
{
    if (sp == NULL || out == NULL || out_len == NULL) {
        return MN_ERR_NULL;
    }
    mn_status_t s = check_reals(sp->w_radps, 2);
    if (s != MN_OK) {
        return s;
    }
    if (cap < MN_PROTO_SETPOINT_ENCODED) {
        return MN_ERR_OVERFLOW;
    }
    byte_writer_t w = {out + 1};
    cw_u8(&w, MN_PROTO_VERSION);
    cw_u8(&w, MN_MSG_SLAVE_SETPOINT);
    cw_u8(&w, seq);
    cw_u8(&w, 9);
    write_setpoint(&w, sp);
    *out_len = frame_finish(out, w.p);
    return MN_OK;
}

mn_status_t mn_proto_encode(const mn_proto_msg_t *msg, uint8_t *out, size_t cap, size_t *out_len)
{
    if (msg == NULL || out == NULL || out_len == NULL) {
        return MN_ERR_NULL;
    }
    mn_status_t s = check_msg(msg);
    if (s != MN_OK) {
        return s;
    }
    const int plen = mn_proto_payload_len(msg->type, msg->u.waypoints.count);
    const size_t raw = (size_t)MN_PROTO_HEADER_LEN + (size_t)plen + MN_PROTO_CRC_LEN;
    if (cap < raw + raw / 254 + 2) {
        return MN_ERR_OVERFLOW;
    }
    byte_writer_t w = {out + 1};
    cw_u8(&w, MN_PROTO_VERSION);
    cw_u8(&w, msg->type);
    cw_u8(&w, msg->seq);
    cw_u8(&w, (uint8_t)plen);
    switch (msg->type) {
    case MN_MSG_SLAVE_SETPOINT:
        write_setpoint(&w, &msg->u.setpoint);
        break;
    case MN_MSG_SLAVE_STATUS:
        for (int i = 0; i < 2; ++i) {
            cw_u32(&w, (uint32_t)msg->u.status.counts[i]);
        }
        for (int i = 0; i < 2; ++i) {
            cw_f32(&w, msg->u.status.speed_radps[i]);
        }
        for (int i = 0; i < 2; ++i) {
            cw_f32(&w, msg->u.status.command[i]);
        }
        cw_u8(&w, msg->u.status.faults);
        cw_u8(&w, msg->u.status.ack_seq);
        break;
    case MN_MSG_HOST_SET_GOAL:
        cw_pose(&w, &msg->u.set_goal.goal);
        break;
    case MN_MSG_HOST_SET_WAYPOINTS:
        cw_u8(&w, msg->u.waypoints.count);
        for (uint8_t i = 0; i < msg->u.waypoints.count; ++i) {
            cw_pose(&w, &msg->u.waypoints.wp[i]);
        }
        break;
    case MN_MSG_HOST_START:
        cw_u8(&w, msg->u.start.odom_mode);
        break;
    case MN_MSG_HOST_STOP:
        break;
    case MN_MSG_HOST_SET_TELEMETRY:
        cw_u16(&w, msg->u.telemetry_cfg.period_ms);
        break;
    case MN_MSG_HOST_SET_LIMITS:
        cw_f32(&w, msg->u.limits.vmax_mps);
        cw_f32(&w, msg->u.limits.amax_mps2);
        cw_f32(&w, msg->u.limits.omega_max_radps);
        cw_f32(&w, msg->u.limits.alpha_max_radps2);
        break;
    case MN_MSG_MASTER_ACK:
        cw_u8(&w, msg->u.ack.acked_seq);
        cw_u8(&w, msg->u.ack.acked_type);
        cw_u8(&w, msg->u.ack.status);
        break;
    case MN_MSG_MASTER_TELEMETRY: {
        const mn_msg_telemetry_t *t = &msg->u.telemetry;
        cw_u32(&w, t->t_ms);
        cw_pose(&w, &t->pose);
        cw_f32(&w, t->chassis.vx_mps);
        cw_f32(&w, t->chassis.vy_mps);
        cw_f32(&w, t->chassis.omega_radps);
        for (int i = 0; i < 4; ++i) {
            cw_f32(&w, t->wheel_set_radps[i]);
        }
        for (int i = 0; i < 4; ++i) {
            cw_f32(&w, t->wheel_meas_radps[i]);
        }
        cw_f32(&w, t->gyro_radps);
        cw_u8(&w, t->slip_mask);
        cw_u8(&w, t->posctl_mode);
        cw_u8(&w, t->target_index);
        cw_u8(&w, t->flags);
        break;
    }
    case MN_MSG_MASTER_REFERENCE:
        cw_u32(&w, msg->u.reference.t_ms);
        cw_pose(&w, &msg->u.reference.ref);
        break;
    default:
        return MN_ERR_RANGE; /* unreachable: check_msg rejected it */
    }
    *out_len = frame_finish(out, w.p);
    return MN_OK;
}

/* ---- parsing ---------------------------------------------------------------------------- */

typedef struct {
    const uint8_t *p;
    bool bad_value;
} reader_t;

static uint8_t rd_u8(reader_t *r) { return *r->p++; }

static uint16_t rd_u16(reader_t *r)
{
    uint16_t v = (uint16_t)(r->p[0] | ((uint16_t)r->p[1] << 8));
    r->p += 2;
    return v;
}

static uint32_t rd_u32(reader_t *r)
{
    uint32_t v = (uint32_t)r->p[0] | ((uint32_t)r->p[1] << 8) | ((uint32_t)r->p[2] << 16) |
                 ((uint32_t)r->p[3] << 24);
    r->p += 4;
    return v;
}

static mn_real_t rd_f32(reader_t *r)
{
    const uint32_t v = rd_u32(r);
    if ((v & 0x7F800000UL) == 0x7F800000UL) {
        r->bad_value = true; /* NaN or infinity on the wire */
        return 0;
    }
    float f;
    memcpy(&f, &v, sizeof f);
    return (mn_real_t)f;
}

static void rd_pose(reader_t *r, mn_pose2d_t *p)
{
    p->x_m = rd_f32(r);
    p->y_m = rd_f32(r);
    p->theta_rad = rd_f32(r);
}

/* Size of the part of mn_proto_msg_t that a message of this type uses (header + its member). */
static size_t used_size(uint8_t type)
{
    const size_t h = offsetof(mn_proto_msg_t, u);
    mn_proto_msg_t *z = NULL;
    switch (type) {
    case MN_MSG_SLAVE_SETPOINT: return h + sizeof z->u.setpoint;
    case MN_MSG_SLAVE_STATUS: return h + sizeof z->u.status;
    case MN_MSG_HOST_SET_GOAL: return h + sizeof z->u.set_goal;
    case MN_MSG_HOST_SET_WAYPOINTS: return h + sizeof z->u.waypoints;
    case MN_MSG_HOST_START: return h + sizeof z->u.start;
    case MN_MSG_HOST_SET_TELEMETRY: return h + sizeof z->u.telemetry_cfg;
    case MN_MSG_HOST_SET_LIMITS: return h + sizeof z->u.limits;
    case MN_MSG_MASTER_ACK: return h + sizeof z->u.ack;
    case MN_MSG_MASTER_TELEMETRY: return h + sizeof z->u.telemetry;
    case MN_MSG_MASTER_REFERENCE: return h + sizeof z->u.reference;
    default: return h;
    }
}

/* Everything after the CRC check. Only the header and the message's own union member are
 * written to *msg, and only on success (decoded into a local first). */
static mn_proto_result_t parse_checked(const uint8_t *frame, size_t n, mn_proto_msg_t *msg)
{
    if (frame[0] != MN_PROTO_VERSION) {
        return MN_PROTO_ERR_VERSION;
    }
    const uint8_t type = frame[1];
    const size_t plen = n - (size_t)(MN_PROTO_HEADER_LEN + MN_PROTO_CRC_LEN);
    const uint8_t count = plen > 0 ? frame[MN_PROTO_HEADER_LEN] : 0;
    const int expect = mn_proto_payload_len(type, count);
    if (expect < 0) {
        return MN_PROTO_ERR_TYPE;
    }
    if (frame[3] != plen || (size_t)expect != plen) {
        return MN_PROTO_ERR_LENGTH;
    }
    const size_t used = used_size(type);
    mn_proto_msg_t m;
    memset(&m, 0, used);
    m.type = type;
    m.seq = frame[2];
    reader_t r = {frame + MN_PROTO_HEADER_LEN, false};
    switch (type) {
    case MN_MSG_SLAVE_SETPOINT:
        m.u.setpoint.w_radps[0] = rd_f32(&r);
        m.u.setpoint.w_radps[1] = rd_f32(&r);
        m.u.setpoint.flags = rd_u8(&r);
        break;
    case MN_MSG_SLAVE_STATUS:
        for (int i = 0; i < 2; ++i) {
            m.u.status.counts[i] = (int32_t)rd_u32(&r);
        }
        for (int i = 0; i < 2; ++i) {
            m.u.status.speed_radps[i] = rd_f32(&r);
        }
        for (int i = 0; i < 2; ++i) {
            m.u.status.command[i] = rd_f32(&r);
        }
        m.u.status.faults = rd_u8(&r);
        m.u.status.ack_seq = rd_u8(&r);
        break;
    case MN_MSG_HOST_SET_GOAL:
        rd_pose(&r, &m.u.set_goal.goal);
        break;
    case MN_MSG_HOST_SET_WAYPOINTS:
        m.u.waypoints.count = rd_u8(&r);
        if (m.u.waypoints.count < 1 || m.u.waypoints.count > MN_PROTO_MAX_WAYPOINTS) {
            return MN_PROTO_ERR_VALUE;
        }
        for (uint8_t i = 0; i < m.u.waypoints.count; ++i) {
            rd_pose(&r, &m.u.waypoints.wp[i]);
        }
        break;
    case MN_MSG_HOST_START:
        m.u.start.odom_mode = rd_u8(&r);
        break;
    case MN_MSG_HOST_STOP:
        break;
    case MN_MSG_HOST_SET_TELEMETRY:
        m.u.telemetry_cfg.period_ms = rd_u16(&r);
        break;
    case MN_MSG_HOST_SET_LIMITS:
        m.u.limits.vmax_mps = rd_f32(&r);
        m.u.limits.amax_mps2 = rd_f32(&r);
        m.u.limits.omega_max_radps = rd_f32(&r);
        m.u.limits.alpha_max_radps2 = rd_f32(&r);
        break;
    case MN_MSG_MASTER_ACK:
        m.u.ack.acked_seq = rd_u8(&r);
        m.u.ack.acked_type = rd_u8(&r);
        m.u.ack.status = rd_u8(&r);
        break;
    case MN_MSG_MASTER_TELEMETRY: {
        mn_msg_telemetry_t *t = &m.u.telemetry;
        t->t_ms = rd_u32(&r);
        rd_pose(&r, &t->pose);
        t->chassis.vx_mps = rd_f32(&r);
        t->chassis.vy_mps = rd_f32(&r);
        t->chassis.omega_radps = rd_f32(&r);
        for (int i = 0; i < 4; ++i) {
            t->wheel_set_radps[i] = rd_f32(&r);
        }
        for (int i = 0; i < 4; ++i) {
            t->wheel_meas_radps[i] = rd_f32(&r);
        }
        t->gyro_radps = rd_f32(&r);
        t->slip_mask = rd_u8(&r);
        t->posctl_mode = rd_u8(&r);
        t->target_index = rd_u8(&r);
        t->flags = rd_u8(&r);
        break;
    }
    case MN_MSG_MASTER_REFERENCE:
        m.u.reference.t_ms = rd_u32(&r);
        rd_pose(&r, &m.u.reference.ref);
        break;
    default:
        return MN_PROTO_ERR_TYPE; /* unreachable: payload_len rejected it */
    }
    if (r.bad_value) {
        return MN_PROTO_ERR_VALUE;
    }
    memcpy(msg, &m, used);
    return MN_PROTO_MSG;
}

mn_proto_result_t mn_proto_parse(const uint8_t *frame, size_t n, mn_proto_msg_t *msg)
{
    if (frame == NULL || msg == NULL || n < (size_t)(MN_PROTO_HEADER_LEN + MN_PROTO_CRC_LEN)) {
        return MN_PROTO_ERR_SHORT;
    }
    if (n > (size_t)MN_PROTO_MAX_FRAME) {
        return MN_PROTO_ERR_OVERFLOW;
    }
    const uint16_t crc = mn_crc16_ccitt(0xFFFF, frame, n - 2);
    if (crc != (uint16_t)(((uint16_t)frame[n - 2] << 8) | frame[n - 1])) {
        return MN_PROTO_ERR_CRC;
    }
    return parse_checked(frame, n, msg);
}

/* ---- streaming decoder ------------------------------------------------------------------ */

static void dec_restart(mn_proto_decoder_t *d)
{
    d->n = 0;
    d->crc = 0xFFFF;
    d->left = 0;
    d->code = 0;
    d->overflow = false;
}

mn_status_t mn_proto_decoder_init(mn_proto_decoder_t *dec)
{
    if (dec == NULL) {
        return MN_ERR_NULL;
    }
    memset(dec, 0, sizeof *dec);
    dec->crc = 0xFFFF;
    return MN_OK;
}

static void dec_append(mn_proto_decoder_t *d, uint8_t b)
{
    if (d->n >= sizeof d->buf) {
        d->overflow = true;
        return;
    }
    d->buf[d->n++] = b;
    d->crc = crc_byte(d->crc, b); /* running CRC: over data + its CRC (MSB first) it ends at 0 */
}

static mn_proto_result_t dec_count(mn_proto_decoder_t *d, mn_proto_result_t r)
{
    d->counts[r]++;
    dec_restart(d);
    return r;
}

mn_proto_result_t mn_proto_decoder_push(mn_proto_decoder_t *dec, uint8_t byte, mn_proto_msg_t *msg)
{
    if (dec == NULL || msg == NULL) {
        return MN_PROTO_NEED_MORE;
    }
    if (byte == 0) {
        if (dec->overflow) {
            return dec_count(dec, MN_PROTO_ERR_OVERFLOW);
        }
        if (dec->code == 0) {
            return MN_PROTO_NEED_MORE; /* empty frame: resynchronisation, ignored */
        }
        if (dec->left != 0) {
            return dec_count(dec, MN_PROTO_ERR_COBS);
        }
        mn_proto_result_t r;
        if (dec->n < (uint16_t)(MN_PROTO_HEADER_LEN + MN_PROTO_CRC_LEN)) {
            r = MN_PROTO_ERR_SHORT;
        } else if (dec->crc != 0) {
            r = MN_PROTO_ERR_CRC;
        } else {
            r = parse_checked(dec->buf, dec->n, msg); /* writes msg only on success */
        }
        if (r == MN_PROTO_MSG) {
            if (dec->have_seq) {
                dec->seq_lost += (uint8_t)(msg->seq - dec->last_seq - 1u);
            }
            dec->have_seq = true;
            dec->last_seq = msg->seq;
        }
        return dec_count(dec, r);
    }
    if (dec->overflow) {
        return MN_PROTO_NEED_MORE;
    }
    if (dec->left == 0) {
        /* a code byte: the previous block (if any, and shorter than 254) ended with a zero */
        if (dec->code != 0 && dec->code != 0xFF) {
            dec_append(dec, 0);
        }
        dec->code = byte;
        dec->left = (uint8_t)(byte - 1);
    } else {
        dec_append(dec, byte);
        dec->left--;
    }
    return MN_PROTO_NEED_MORE;
}

mn_proto_result_t mn_proto_decoder_feed(mn_proto_decoder_t *dec, const uint8_t *data, size_t n,
                                        size_t *consumed, mn_proto_msg_t *msg)
{
    size_t i = 0;
    mn_proto_result_t r = MN_PROTO_NEED_MORE;
    if (dec != NULL && data != NULL && msg != NULL) {
        while (i < n) {
            r = mn_proto_decoder_push(dec, data[i++], msg);
            if (r != MN_PROTO_NEED_MORE) {
                break;
            }
        }
    }
    if (consumed != NULL) {
        *consumed = i;
    }
    return r;
}

const char *mn_proto_result_str(mn_proto_result_t result)
{
    switch (result) {
    case MN_PROTO_NEED_MORE: return "need more bytes";
    case MN_PROTO_MSG: return "message";
    case MN_PROTO_ERR_COBS: return "cobs structure error";
    case MN_PROTO_ERR_OVERFLOW: return "frame too long";
    case MN_PROTO_ERR_SHORT: return "frame too short";
    case MN_PROTO_ERR_CRC: return "crc mismatch";
    case MN_PROTO_ERR_VERSION: return "unsupported version";
    case MN_PROTO_ERR_TYPE: return "unknown message type";
    case MN_PROTO_ERR_LENGTH: return "wrong payload length";
    case MN_PROTO_ERR_VALUE: return "invalid field value";
    case MN_PROTO_RESULT_COUNT: break;
    }
    return "unknown result";
}
