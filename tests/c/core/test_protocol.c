/* Wire protocol: CRC check value, COBS against a reference encoder written here from the
 * published algorithm (and checked on the published examples), hand-built frames, round trips,
 * streaming, every rejection path, sequence gaps and exhaustive single-byte corruption. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <string.h>
#include <math.h>
#include <cmocka.h>

#include "mecanav/protocol.h"

/* Reference COBS (Cheshire & Baker 1999), the straightforward way; returns the length without
 * the delimiter. */
static size_t ref_cobs(const uint8_t *in, size_t n, uint8_t *out)
{
    size_t code_pos = 0, o = 1;
    uint8_t code = 1;
    for (size_t i = 0; i < n; ++i) {
        if (in[i] == 0) {
            out[code_pos] = code;
            code = 1;
            code_pos = o++;
        } else {
            out[o++] = in[i];
            code++;
            if (code == 0xFF) {
                out[code_pos] = code;
                code = 1;
                code_pos = o++;
            }
        }
    }
    out[code_pos] = code;
    return o;
}

static void test_crc_check_value(void **state)
{
    (void)state;
    const uint8_t s[] = "123456789";
    assert_int_equal(mn_crc16_ccitt(0xFFFF, s, 9), 0x29B1);
    /* split computation continues the same register */
    assert_int_equal(mn_crc16_ccitt(mn_crc16_ccitt(0xFFFF, s, 4), s + 4, 5), 0x29B1);
    assert_int_equal(mn_crc16_ccitt(0xFFFF, s, 0), 0xFFFF);
}

static void test_ref_cobs_published_examples(void **state)
{
    (void)state;
    uint8_t out[8];
    const uint8_t a[] = {0x00};
    assert_int_equal(ref_cobs(a, 1, out), 2);
    assert_memory_equal(out, ((uint8_t[]){0x01, 0x01}), 2);
    const uint8_t b[] = {0x11, 0x22, 0x00, 0x33};
    assert_int_equal(ref_cobs(b, 4, out), 5);
    assert_memory_equal(out, ((uint8_t[]){0x03, 0x11, 0x22, 0x02, 0x33}), 5);
    const uint8_t c[] = {0x11, 0x00, 0x00, 0x00};
    assert_int_equal(ref_cobs(c, 4, out), 5);
    assert_memory_equal(out, ((uint8_t[]){0x02, 0x11, 0x01, 0x01, 0x01}), 5);
}

/* HOST_STOP, seq 5, built byte by byte from the frame diagram. */
static void test_hand_built_frame(void **state)
{
    (void)state;
    uint8_t raw[6] = {1, 0x13, 5, 0, 0, 0};
    uint16_t crc = mn_crc16_ccitt(0xFFFF, raw, 4);
    raw[4] = (uint8_t)(crc >> 8);
    raw[5] = (uint8_t)crc;
    uint8_t expect[64];
    size_t elen = ref_cobs(raw, 6, expect);
    expect[elen++] = 0;

    mn_proto_msg_t m;
    memset(&m, 0, sizeof m);
    m.type = MN_MSG_HOST_STOP;
    m.seq = 5;
    uint8_t out[MN_PROTO_MAX_ENCODED];
    size_t n = 0;
    assert_int_equal(mn_proto_encode(&m, out, sizeof out, &n), MN_OK);
    assert_int_equal(n, elen);
    assert_memory_equal(out, expect, n);

    /* SLAVE_SETPOINT 1.0 and -2.5 rad/s, flags ENABLE: float32 LE 0x3F800000, 0xC0200000 */
    const uint8_t sp_raw_head[] = {1, 0x01, 9, 9, 0x00, 0x00, 0x80, 0x3F, 0x00, 0x00, 0x20, 0xC0, 0x01};
    uint8_t sp_raw[15];
    memcpy(sp_raw, sp_raw_head, 13);
    crc = mn_crc16_ccitt(0xFFFF, sp_raw, 13);
    sp_raw[13] = (uint8_t)(crc >> 8);
    sp_raw[14] = (uint8_t)crc;
    elen = ref_cobs(sp_raw, 15, expect);
    expect[elen++] = 0;
    memset(&m, 0, sizeof m);
    m.type = MN_MSG_SLAVE_SETPOINT;
    m.seq = 9;
    m.u.setpoint.w_radps[0] = 1.0;
    m.u.setpoint.w_radps[1] = -2.5;
    m.u.setpoint.flags = MN_SETPOINT_ENABLE;
    assert_int_equal(mn_proto_encode(&m, out, sizeof out, &n), MN_OK);
    assert_int_equal(n, elen);
    assert_memory_equal(out, expect, n);
    for (size_t i = 0; i + 1 < n; ++i) {
        assert_int_not_equal(out[i], 0);
    }
    /* the master's direct encoder gives the same bytes */
    uint8_t out2[MN_PROTO_SETPOINT_ENCODED];
    size_t n2 = 0;
    assert_int_equal(mn_proto_encode_setpoint(&m.u.setpoint, 9, out2, sizeof out2, &n2), MN_OK);
    assert_int_equal(n2, elen);
    assert_memory_equal(out2, expect, n2);
}

/* A message of this type and seq with every other byte zero. */
static mn_proto_msg_t blank_msg(uint8_t type, uint8_t seq)
{
    mn_proto_msg_t m;
    memset(&m, 0, sizeof m);
    m.type = type;
    m.seq = seq;
    return m;
}

static uint32_t xorshift32(uint32_t *x)
{
    *x ^= *x << 13;
    *x ^= *x >> 17;
    *x ^= *x << 5;
    return *x;
}

/* A fast-path frame is byte for byte mn_proto_encode's frame of the same message. */
static void assert_generic_frame(const mn_proto_msg_t *m, const uint8_t *fast, size_t n_fast)
{
    uint8_t a[MN_PROTO_MAX_ENCODED];
    size_t na = 0;
    assert_int_equal(mn_proto_encode(m, a, sizeof a, &na), MN_OK);
    assert_int_equal(na, n_fast);
    assert_memory_equal(a, fast, na);
}

static void assert_all_bytes(const uint8_t *b, size_t n, uint8_t v)
{
    for (size_t i = 0; i < n; ++i) {
        assert_int_equal(b[i], v);
    }
}

/* mn_proto_encode_setpoint == mn_proto_encode for setpoints with zero bytes in every position
 * (COBS blocks of every length), and the same errors with nothing written. */
static void test_encode_setpoint_direct(void **state)
{
    (void)state;
    uint32_t x = 99u;
    for (int k = 0; k < 5000; ++k) {
        mn_proto_msg_t m = blank_msg(MN_MSG_SLAVE_SETPOINT, (uint8_t)k);
        for (int i = 0; i < 2; ++i) {
            uint32_t b = xorshift32(&x) & ((k & 1) ? 0x00FF00FFu : 0xFFFF0000u); /* zero bytes on purpose */
            b &= 0xBFFFFFFFu;                                        /* finite */
            float f;
            memcpy(&f, &b, sizeof f);
            m.u.setpoint.w_radps[i] = (mn_real_t)f;
        }
        m.u.setpoint.flags = (uint8_t)(x >> 24) & 3u;
        uint8_t b2[MN_PROTO_SETPOINT_ENCODED];
        size_t nb = 0;
        assert_int_equal(mn_proto_encode_setpoint(&m.u.setpoint, m.seq, b2, sizeof b2, &nb), MN_OK);
        assert_generic_frame(&m, b2, nb);
    }
    mn_msg_slave_setpoint_t sp = {{1.0, NAN}, 0};
    uint8_t out[MN_PROTO_SETPOINT_ENCODED];
    memset(out, 0xAA, sizeof out);
    size_t n = 7;
    assert_int_equal(mn_proto_encode_setpoint(&sp, 0, out, sizeof out, &n), MN_ERR_NONFINITE);
    sp.w_radps[1] = 1e300;
    assert_int_equal(mn_proto_encode_setpoint(&sp, 0, out, sizeof out, &n), MN_ERR_RANGE);
    sp.w_radps[1] = 2.0;
    assert_int_equal(mn_proto_encode_setpoint(&sp, 0, out, sizeof out - 1, &n), MN_ERR_OVERFLOW);
    assert_int_equal(mn_proto_encode_setpoint(NULL, 0, out, sizeof out, &n), MN_ERR_NULL);
    assert_int_equal(n, 7);
    assert_all_bytes(out, sizeof out, 0xAA);
}

/* CRC-16/CCITT-FALSE bit by bit from its definition (poly 0x1021, MSB first), independent of the
 * core's table. */
static uint16_t ref_crc16(uint16_t crc, const uint8_t *d, size_t n)
{
    for (size_t i = 0; i < n; ++i) {
        crc ^= (uint16_t)(d[i] << 8);
        for (int b = 0; b < 8; ++b) {
            crc = (crc & 0x8000u) ? (uint16_t)((crc << 1) ^ 0x1021u) : (uint16_t)(crc << 1);
        }
    }
    return crc;
}

/* SLAVE_SETPOINT_Q known answer, from the layout in docs/protocol.md: seq 9, w = 256 (1 rad/s)
 * and -640 (-2.5 rad/s), flags ENABLE. int16 LE: 00 01, 80 FD. */
static void test_setpoint_q_known_answer(void **state)
{
    (void)state;
    uint8_t raw[11] = {0x01, 0x03, 0x09, 0x05, 0x00, 0x01, 0x80, 0xFD, 0x01, 0, 0};
    const uint16_t crc = ref_crc16(0xFFFF, raw, 9);
    raw[9] = (uint8_t)(crc >> 8);
    raw[10] = (uint8_t)crc;
    assert_int_equal(ref_crc16(0xFFFF, (const uint8_t *)"123456789", 9), 0x29B1); /* the reference itself */
    uint8_t expect[16];
    size_t elen = ref_cobs(raw, 11, expect);
    expect[elen++] = 0;
    assert_int_equal(elen, MN_PROTO_SETPOINT_Q_ENCODED);
    /* the same frame written out by hand: CRC 0x6BBB of the 9 bytes (computed offline with the
     * bitwise definition), COBS: the first block ends at the zero after len, the second runs to
     * the end (no zero in 01 80 FD 01 6B BB) */
    assert_int_equal(crc, 0x6BBB);
    const uint8_t literal[13] = {0x05, 0x01, 0x03, 0x09, 0x05, 0x07, 0x01, 0x80, 0xFD, 0x01, 0x6B, 0xBB, 0x00};
    assert_memory_equal(expect, literal, 13);
    mn_proto_msg_t m;
    memset(&m, 0, sizeof m);
    m.type = MN_MSG_SLAVE_SETPOINT_Q;
    m.seq = 9;
    m.u.setpoint_q.w_q8radps[0] = 256;
    m.u.setpoint_q.w_q8radps[1] = -640;
    m.u.setpoint_q.flags = MN_SETPOINT_ENABLE;
    uint8_t out[MN_PROTO_MAX_ENCODED];
    size_t n = 0;
    assert_int_equal(mn_proto_encode(&m, out, sizeof out, &n), MN_OK);
    assert_int_equal(n, elen);
    assert_memory_equal(out, expect, n);
    uint8_t fast[MN_PROTO_SETPOINT_Q_ENCODED];
    assert_int_equal(mn_proto_encode_setpoint_q(&m.u.setpoint_q, 9, fast, sizeof fast, &n), MN_OK);
    assert_int_equal(n, elen);
    assert_memory_equal(fast, expect, n);
    /* the fast path's precomputed register is the CRC of (version, type) */
    assert_int_equal(ref_crc16(0xFFFF, raw, 2), 0x1E5D);
    mn_proto_msg_t back;
    memset(&back, 0, sizeof back);
    assert_int_equal(mn_proto_parse(raw, 11, &back), MN_PROTO_MSG);
    assert_memory_equal(&back, &m, sizeof m);
}

/* mn_proto_encode_setpoint_q == mn_proto_encode on every seq and payloads with zero bytes in
 * every position, the int16 extremes included; errors write nothing. */
static void test_encode_setpoint_q_direct(void **state)
{
    (void)state;
    static const int16_t edge[] = {0, 1, -1, 255, 256, -256, 32767, -32768, 0x00FF, (int16_t)0xFF00};
    uint32_t x = 12345u;
    for (int k = 0; k < 20000; ++k) {
        mn_proto_msg_t m = blank_msg(MN_MSG_SLAVE_SETPOINT_Q, (uint8_t)k);
        for (int i = 0; i < 2; ++i) {
            uint16_t v = (uint16_t)(xorshift32(&x) >> 8);
            switch ((x >> 3) & 3u) {
            case 0: v &= 0x00FFu; break; /* a zero high byte */
            case 1: v &= 0xFF00u; break; /* a zero low byte */
            case 2: v = (uint16_t)edge[(x >> 5) % (sizeof edge / sizeof edge[0])]; break;
            default: break;
            }
            m.u.setpoint_q.w_q8radps[i] = (int16_t)(v >= 0x8000u ? (int32_t)v - 65536 : (int32_t)v);
        }
        m.u.setpoint_q.flags = (uint8_t)(x >> 24);
        uint8_t b[MN_PROTO_SETPOINT_Q_ENCODED];
        size_t nb = 0;
        assert_int_equal(mn_proto_encode_setpoint_q(&m.u.setpoint_q, m.seq, b, sizeof b, &nb), MN_OK);
        assert_int_equal(nb, MN_PROTO_SETPOINT_Q_ENCODED);
        assert_generic_frame(&m, b, nb);
        /* and it decodes back to the same message */
        mn_proto_decoder_t d;
        mn_proto_decoder_init(&d);
        mn_proto_msg_t got[1];
        int cnt = 0;
        for (size_t i = 0; i < nb; ++i) {
            mn_proto_msg_t one;
            memset(&one, 0, sizeof one);
            if (mn_proto_decoder_push(&d, b[i], &one) == MN_PROTO_MSG) {
                got[cnt++] = one;
            }
        }
        assert_int_equal(cnt, 1);
        assert_memory_equal(&got[0], &m, sizeof m);
    }
    mn_msg_slave_setpoint_q_t sp = {{100, -100}, MN_SETPOINT_ENABLE};
    uint8_t out[MN_PROTO_SETPOINT_Q_ENCODED];
    memset(out, 0xAA, sizeof out);
    size_t n = 7;
    assert_int_equal(mn_proto_encode_setpoint_q(&sp, 0, out, sizeof out - 1, &n), MN_ERR_OVERFLOW);
    assert_int_equal(mn_proto_encode_setpoint_q(NULL, 0, out, sizeof out, &n), MN_ERR_NULL);
    assert_int_equal(mn_proto_encode_setpoint_q(&sp, 0, NULL, sizeof out, &n), MN_ERR_NULL);
    assert_int_equal(mn_proto_encode_setpoint_q(&sp, 0, out, sizeof out, NULL), MN_ERR_NULL);
    assert_int_equal(n, 7);
    assert_all_bytes(out, sizeof out, 0xAA);
}

/* Parse a raw (unstuffed) frame whose CRC is filled in here. */
static mn_proto_result_t parse_with_crc(uint8_t *raw, size_t n, mn_proto_msg_t *m)
{
    const uint16_t crc = ref_crc16(0xFFFF, raw, n - 2);
    raw[n - 2] = (uint8_t)(crc >> 8);
    raw[n - 1] = (uint8_t)crc;
    return mn_proto_parse(raw, n, m);
}

/* MASTER_HEALTH built byte by byte from the table in docs/protocol.md: every field little-endian
 * in the listed order; a wrong length is rejected. */
static void test_health_hand_built(void **state)
{
    (void)state;
    uint8_t raw[4 + 21 + 2] = {0x01, 0x23, 9, 21,
                               0x01, 0x02, 0x03, 0x04, /* t_ms 0x04030201 */
                               0x10, 0x27,             /* gyro_ok 10000 */
                               0x05, 0x01,             /* gyro_bad 261 */
                               0x32, 0x00,             /* gyro_bad_permille 50 */
                               0x04, 0x03,             /* start_block 4, last_refusal 3 */
                               0x02, 0x00, 0x00, 0x01, /* slave_missed 2, 256 */
                               0xFF, 0xFF, 0x00, 0x00, /* slave_rejects 65535, 0 */
                               0x08,                   /* frozen_mask: RR */
                               0, 0};
    mn_proto_msg_t m;
    assert_int_equal(parse_with_crc(raw, sizeof raw, &m), MN_PROTO_MSG);
    assert_int_equal(m.type, MN_MSG_MASTER_HEALTH);
    assert_int_equal(m.seq, 9);
    assert_int_equal(m.u.health.t_ms, 0x04030201u);
    assert_int_equal(m.u.health.gyro_ok, 10000);
    assert_int_equal(m.u.health.gyro_bad, 261);
    assert_int_equal(m.u.health.gyro_bad_permille, 50);
    assert_int_equal(m.u.health.start_block, MN_START_GYRO_BAD_RATE);
    assert_int_equal(m.u.health.last_refusal, MN_START_GYRO_CAL);
    assert_int_equal(m.u.health.slave_missed[0], 2);
    assert_int_equal(m.u.health.slave_missed[1], 256);
    assert_int_equal(m.u.health.slave_rejects[0], 65535);
    assert_int_equal(m.u.health.slave_rejects[1], 0);
    assert_int_equal(m.u.health.frozen_mask, 0x08);
    /* and the encoder writes exactly these bytes (COBS-stuffed) */
    uint8_t out[MN_PROTO_MAX_ENCODED], ref[MN_PROTO_MAX_ENCODED];
    size_t n = 0;
    assert_int_equal(mn_proto_encode(&m, out, sizeof out, &n), MN_OK);
    const size_t nr = ref_cobs(raw, sizeof raw, ref);
    assert_int_equal(n, nr + 1);
    assert_memory_equal(out, ref, nr);
    raw[3] = 20;
    assert_int_equal(parse_with_crc(raw, sizeof raw - 1, &m), MN_PROTO_ERR_LENGTH);
}

/* Wrong lengths are rejected; flags follow SLAVE_SETPOINT's rules: both types carry every flags
 * byte unchanged (the receiver acts on the defined bits), so no value is rejected by one and
 * accepted by the other. */
static void test_setpoint_q_length_and_flags(void **state)
{
    (void)state;
    mn_proto_msg_t m;
    memset(&m, 0x5A, sizeof m);
    const mn_proto_msg_t before = m;
    uint8_t f4[10] = {1, 0x03, 0, 4, 1, 2, 3, 4, 0, 0};   /* 4 payload bytes, len 4 */
    assert_int_equal(parse_with_crc(f4, sizeof f4, &m), MN_PROTO_ERR_LENGTH);
    uint8_t f6[12] = {1, 0x03, 0, 6, 1, 2, 3, 4, 1, 9, 0, 0}; /* 6 payload bytes, len 6 */
    assert_int_equal(parse_with_crc(f6, sizeof f6, &m), MN_PROTO_ERR_LENGTH);
    uint8_t flen[11] = {1, 0x03, 0, 9, 1, 2, 3, 4, 1, 0, 0}; /* len says 9 (the float one's), 5 sent */
    assert_int_equal(parse_with_crc(flen, sizeof flen, &m), MN_PROTO_ERR_LENGTH);
    uint8_t f9[15] = {1, 0x03, 0, 9, 0, 0, 0x80, 0x3F, 0, 0, 0, 0, 1, 0, 0}; /* a float payload as type 3 */
    assert_int_equal(parse_with_crc(f9, sizeof f9, &m), MN_PROTO_ERR_LENGTH);
    assert_memory_equal(&m, &before, sizeof m); /* nothing written on rejection */
    for (int fl = 0; fl < 256; ++fl) {
        uint8_t q[11] = {1, MN_MSG_SLAVE_SETPOINT_Q, 3, 5, 0x00, 0x80, 0xFF, 0x7F, (uint8_t)fl, 0, 0};
        uint8_t f[15] = {1, MN_MSG_SLAVE_SETPOINT, 3, 9, 0, 0, 0x80, 0x3F, 0, 0, 0x80, 0xBF, (uint8_t)fl, 0, 0};
        mn_proto_msg_t mq, mf;
        const mn_proto_result_t rq = parse_with_crc(q, sizeof q, &mq);
        const mn_proto_result_t rf = parse_with_crc(f, sizeof f, &mf);
        assert_int_equal(rq, rf);
        assert_int_equal(rq, MN_PROTO_MSG);
        assert_int_equal(mq.u.setpoint_q.flags, fl);
        assert_int_equal(mf.u.setpoint.flags, fl);
        assert_int_equal(mq.u.setpoint_q.w_q8radps[0], -32768);
        assert_int_equal(mq.u.setpoint_q.w_q8radps[1], 32767);
    }
}

static mn_proto_msg_t sample(uint8_t type, uint8_t seq)
{
    mn_proto_msg_t m = blank_msg(type, seq);
    switch (type) {
    case MN_MSG_SLAVE_SETPOINT:
        m.u.setpoint.w_radps[0] = 12.25;
        m.u.setpoint.w_radps[1] = -0.5;
        m.u.setpoint.flags = MN_SETPOINT_ENABLE | MN_SETPOINT_RESET_PID;
        break;
    case MN_MSG_SLAVE_SETPOINT_Q:
        m.u.setpoint_q.w_q8radps[0] = 3136; /* 12.25 rad/s */
        m.u.setpoint_q.w_q8radps[1] = -128; /* -0.5 rad/s */
        m.u.setpoint_q.flags = MN_SETPOINT_ENABLE | MN_SETPOINT_RESET_PID;
        break;
    case MN_MSG_SLAVE_STATUS:
        m.u.status.counts[0] = -123456789;
        m.u.status.counts[1] = 2147483647;
        m.u.status.speed_radps[0] = 3.0;
        m.u.status.speed_radps[1] = -48.125;
        m.u.status.command[0] = 0.75;
        m.u.status.command[1] = -1.0;
        m.u.status.faults = MN_FAULT_WATCHDOG | MN_FAULT_ENCODER;
        m.u.status.ack_seq = 200;
        break;
    case MN_MSG_HOST_SET_GOAL:
        m.u.set_goal.goal.x_m = 2.5;
        m.u.set_goal.goal.y_m = -1.0;
        m.u.set_goal.goal.theta_rad = 0.25;
        break;
    case MN_MSG_HOST_SET_WAYPOINTS:
        m.u.waypoints.count = 16;
        for (int i = 0; i < 16; ++i) {
            m.u.waypoints.wp[i].x_m = 0.5 * i;
            m.u.waypoints.wp[i].y_m = -0.25 * i;
            m.u.waypoints.wp[i].theta_rad = 0.125 * (i % 5);
        }
        break;
    case MN_MSG_HOST_START: m.u.start.odom_mode = 3; break;
    case MN_MSG_HOST_SET_TELEMETRY: m.u.telemetry_cfg.period_ms = 40000; break;
    case MN_MSG_MASTER_ACK:
        m.u.ack.acked_seq = 17;
        m.u.ack.acked_type = MN_MSG_HOST_SET_GOAL;
        m.u.ack.status = MN_ERR_RANGE;
        break;
    case MN_MSG_MASTER_TELEMETRY: {
        mn_msg_telemetry_t *t = &m.u.telemetry;
        t->t_ms = 4000000000u;
        t->pose.x_m = 1.5;
        t->pose.y_m = 0.0;
        t->pose.theta_rad = -3.0;
        t->chassis.vx_mps = 0.5;
        t->chassis.vy_mps = -0.25;
        t->chassis.omega_radps = 0.0625;
        for (int i = 0; i < 4; ++i) {
            t->wheel_set_radps[i] = 10.0 + i;
            t->wheel_meas_radps[i] = -10.0 - i;
        }
        t->gyro_radps = 0.001953125;
        t->slip_mask = 0x04;
        t->posctl_mode = 1;
        t->target_index = 15;
        t->flags = MN_TELEM_ARRIVED | MN_TELEM_GYRO_FAULT;
        break;
    }
    case MN_MSG_HOST_SET_LIMITS:
        m.u.limits.vmax_mps = 0.5;
        m.u.limits.amax_mps2 = 1.25;
        m.u.limits.omega_max_radps = 3.0;
        m.u.limits.alpha_max_radps2 = 6.5;
        break;
    case MN_MSG_MASTER_REFERENCE:
        m.u.reference.t_ms = 123456u;
        m.u.reference.ref.x_m = 0.375;
        m.u.reference.ref.y_m = -2.0;
        m.u.reference.ref.theta_rad = 1.5;
        break;
    case MN_MSG_MASTER_HEALTH:
        m.u.health.t_ms = 4000000001u;
        m.u.health.gyro_ok = 65535;
        m.u.health.gyro_bad = 513;
        m.u.health.gyro_bad_permille = 1000;
        m.u.health.start_block = MN_START_GYRO_BAD_RATE;
        m.u.health.last_refusal = MN_START_GYRO_DEAD;
        m.u.health.slave_missed[0] = 7;
        m.u.health.slave_missed[1] = 40000;
        m.u.health.slave_rejects[0] = 1;
        m.u.health.slave_rejects[1] = 258;
        m.u.health.frozen_mask = 0x04;
        break;
    default: break;
    }
    return m;
}

static const uint8_t all_types[] = {MN_MSG_SLAVE_SETPOINT, MN_MSG_SLAVE_STATUS, MN_MSG_HOST_SET_GOAL,
                                    MN_MSG_HOST_SET_WAYPOINTS, MN_MSG_HOST_START, MN_MSG_HOST_STOP,
                                    MN_MSG_HOST_SET_TELEMETRY, MN_MSG_MASTER_ACK, MN_MSG_MASTER_TELEMETRY,
                                    MN_MSG_MASTER_REFERENCE, MN_MSG_HOST_SET_LIMITS, MN_MSG_SLAVE_SETPOINT_Q,
                                    MN_MSG_MASTER_HEALTH};

static void feed_all(mn_proto_decoder_t *d, const uint8_t *b, size_t n, mn_proto_msg_t *got, int *count,
                     int max)
{
    for (size_t i = 0; i < n; ++i) {
        mn_proto_msg_t m;
        memset(&m, 0, sizeof m);
        if (mn_proto_decoder_push(d, b[i], &m) == MN_PROTO_MSG && *count < max) {
            got[(*count)++] = m;
        }
    }
}

static void test_round_trip_every_type(void **state)
{
    (void)state;
    const int payload[] = {9, 26, 12, 1 + 12 * 16, 1, 0, 2, 3, 68, 16, 16, 5, 21};
    for (size_t k = 0; k < sizeof all_types; ++k) {
        mn_proto_msg_t m = sample(all_types[k], (uint8_t)(k + 250));
        assert_int_equal(mn_proto_payload_len(all_types[k], 16), payload[k]);
        uint8_t out[MN_PROTO_MAX_ENCODED];
        size_t n = 0;
        assert_int_equal(mn_proto_encode(&m, out, sizeof out, &n), MN_OK);
        assert_true(n <= MN_PROTO_MAX_ENCODED);
        assert_int_equal(out[n - 1], 0);
        mn_proto_decoder_t d;
        mn_proto_decoder_init(&d);
        mn_proto_msg_t got[1];
        int cnt = 0;
        feed_all(&d, out, n, got, &cnt, 1);
        assert_int_equal(cnt, 1);
        assert_memory_equal(&got[0], &m, sizeof m);
        assert_int_equal(d.counts[MN_PROTO_MSG], 1);
    }
    /* the biggest message exactly fills the decoder buffer */
    assert_int_equal(MN_PROTO_MAX_FRAME, 4 + 193 + 2);
}

static void test_stream_with_noise(void **state)
{
    (void)state;
    uint8_t stream[4096];
    size_t len = 0;
    /* leading garbage without a delimiter, then a resync zero */
    for (int i = 0; i < 37; ++i) {
        stream[len++] = (uint8_t)(i * 7 + 1);
    }
    stream[len++] = 0;
    for (size_t k = 0; k < sizeof all_types; ++k) {
        mn_proto_msg_t m = sample(all_types[k], (uint8_t)k);
        size_t n = 0;
        assert_int_equal(mn_proto_encode(&m, stream + len, sizeof stream - len, &n), MN_OK);
        len += n;
        stream[len++] = 0; /* empty frames between messages are ignored */
    }
    mn_proto_decoder_t d;
    mn_proto_decoder_init(&d);
    mn_proto_msg_t got[16];
    int cnt = 0;
    /* through feed(): stops after each completed frame */
    size_t pos = 0;
    while (pos < len) {
        size_t used = 0;
        mn_proto_msg_t m;
        memset(&m, 0, sizeof m); /* only the message's own union member is written */
        mn_proto_result_t r = mn_proto_decoder_feed(&d, stream + pos, len - pos, &used, &m);
        assert_true(used > 0);
        pos += used;
        if (r == MN_PROTO_MSG) {
            got[cnt++] = m;
        }
    }
    assert_int_equal(cnt, (int)sizeof all_types);
    for (int k = 0; k < cnt; ++k) {
        mn_proto_msg_t m = sample(all_types[k], (uint8_t)k);
        assert_memory_equal(&got[k], &m, sizeof m);
    }
    assert_int_equal(d.counts[MN_PROTO_MSG], sizeof all_types);
    assert_int_equal(d.seq_lost, 0);
    /* the 37 garbage bytes formed one rejected frame */
    uint32_t rejected = 0;
    for (int r = MN_PROTO_ERR_COBS; r < MN_PROTO_RESULT_COUNT; ++r) {
        rejected += d.counts[r];
    }
    assert_int_equal(rejected, 1);
}

/* Stuff a raw frame (fixing its CRC when fix_crc) and feed it; return the final result. */
static mn_proto_result_t feed_raw(mn_proto_decoder_t *d, uint8_t *raw, size_t n, int fix_crc)
{
    if (fix_crc) {
        uint16_t crc = mn_crc16_ccitt(0xFFFF, raw, n - 2);
        raw[n - 2] = (uint8_t)(crc >> 8);
        raw[n - 1] = (uint8_t)crc;
    }
    uint8_t enc[512];
    size_t e = ref_cobs(raw, n, enc);
    enc[e++] = 0;
    mn_proto_result_t r = MN_PROTO_NEED_MORE;
    mn_proto_msg_t m;
    for (size_t i = 0; i < e; ++i) {
        r = mn_proto_decoder_push(d, enc[i], &m);
        if (i + 1 < e) {
            assert_int_equal(r, MN_PROTO_NEED_MORE);
        }
    }
    return r;
}

static void test_rejections(void **state)
{
    (void)state;
    mn_proto_decoder_t d;
    mn_proto_decoder_init(&d);
    uint8_t raw[300];

    /* good STOP frame as a control */
    const uint8_t stop[] = {1, MN_MSG_HOST_STOP, 0, 0, 0, 0};
    memcpy(raw, stop, 6);
    assert_int_equal(feed_raw(&d, raw, 6, 1), MN_PROTO_MSG);
    /* CRC wrong */
    memcpy(raw, stop, 6);
    feed_raw(&d, raw, 6, 1);
    memcpy(raw, stop, 6);
    raw[4] = 0x12;
    raw[5] = 0x34;
    assert_int_equal(feed_raw(&d, raw, 6, 0), MN_PROTO_ERR_CRC);
    /* version 2 with a valid CRC */
    memcpy(raw, stop, 6);
    raw[0] = 2;
    assert_int_equal(feed_raw(&d, raw, 6, 1), MN_PROTO_ERR_VERSION);
    /* unknown type */
    memcpy(raw, stop, 6);
    raw[1] = 0x7F;
    assert_int_equal(feed_raw(&d, raw, 6, 1), MN_PROTO_ERR_TYPE);
    /* len field disagrees with the frame */
    memcpy(raw, stop, 6);
    raw[3] = 1;
    assert_int_equal(feed_raw(&d, raw, 6, 1), MN_PROTO_ERR_LENGTH);
    /* STOP with one payload byte (len consistent, but STOP has none) */
    const uint8_t stop1[] = {1, MN_MSG_HOST_STOP, 0, 1, 7, 0, 0};
    memcpy(raw, stop1, 7);
    assert_int_equal(feed_raw(&d, raw, 7, 1), MN_PROTO_ERR_LENGTH);
    /* too short */
    const uint8_t shortf[] = {1, 0x13, 0, 0, 0};
    memcpy(raw, shortf, 5);
    assert_int_equal(feed_raw(&d, raw, 5, 0), MN_PROTO_ERR_SHORT);
    /* waypoint count 0 (length 1 matches 1 + 12*0) and 17 */
    const uint8_t wp0[] = {1, MN_MSG_HOST_SET_WAYPOINTS, 0, 1, 0, 0, 0};
    memcpy(raw, wp0, 7);
    assert_int_equal(feed_raw(&d, raw, 7, 1), MN_PROTO_ERR_VALUE);
    memset(raw, 0x3F, sizeof raw);
    raw[0] = 1;
    raw[1] = MN_MSG_HOST_SET_WAYPOINTS;
    raw[2] = 0;
    raw[3] = (uint8_t)(1 + 12 * 17); /* 205 */
    raw[4] = 17;
    assert_int_equal(feed_raw(&d, raw, 4 + 205 + 2, 1), MN_PROTO_ERR_OVERFLOW);
    /* NaN on the wire */
    const uint8_t nan_sp[] = {1, MN_MSG_SLAVE_SETPOINT, 0, 9, 0x00, 0x00, 0xC0, 0x7F, 0, 0, 0, 0, 1, 0, 0};
    memcpy(raw, nan_sp, 15);
    assert_int_equal(feed_raw(&d, raw, 15, 1), MN_PROTO_ERR_VALUE);
    /* +inf */
    memcpy(raw, nan_sp, 15);
    raw[6] = 0x80;
    assert_int_equal(feed_raw(&d, raw, 15, 1), MN_PROTO_ERR_VALUE);

    /* delimiter inside a COBS block */
    mn_proto_msg_t m;
    const uint8_t trunc[] = {0x05, 1, 2, 0};
    for (size_t i = 0; i < 3; ++i) {
        assert_int_equal(mn_proto_decoder_push(&d, trunc[i], &m), MN_PROTO_NEED_MORE);
    }
    assert_int_equal(mn_proto_decoder_push(&d, 0, &m), MN_PROTO_ERR_COBS);
    /* far too long: discarded to the next delimiter, then decoding resumes */
    for (int i = 0; i < 1000; ++i) {
        assert_int_equal(mn_proto_decoder_push(&d, 0x42, &m), MN_PROTO_NEED_MORE);
    }
    assert_int_equal(mn_proto_decoder_push(&d, 0, &m), MN_PROTO_ERR_OVERFLOW);
    memcpy(raw, stop, 6);
    assert_int_equal(feed_raw(&d, raw, 6, 1), MN_PROTO_MSG);

    assert_int_equal(d.counts[MN_PROTO_MSG], 3);
    assert_int_equal(d.counts[MN_PROTO_ERR_CRC], 1);
    assert_int_equal(d.counts[MN_PROTO_ERR_VERSION], 1);
    assert_int_equal(d.counts[MN_PROTO_ERR_TYPE], 1);
    assert_int_equal(d.counts[MN_PROTO_ERR_LENGTH], 2);
    assert_int_equal(d.counts[MN_PROTO_ERR_SHORT], 1);
    assert_int_equal(d.counts[MN_PROTO_ERR_VALUE], 3);
    assert_int_equal(d.counts[MN_PROTO_ERR_OVERFLOW], 2);
    assert_int_equal(d.counts[MN_PROTO_ERR_COBS], 1);
    for (int r = 0; r < MN_PROTO_RESULT_COUNT; ++r) {
        assert_true(strlen(mn_proto_result_str((mn_proto_result_t)r)) > 0);
    }
}

static void test_sequence_gaps(void **state)
{
    (void)state;
    mn_proto_decoder_t d;
    mn_proto_decoder_init(&d);
    const uint8_t seqs[] = {254, 255, 0, 3, 4, 10};
    for (size_t k = 0; k < sizeof seqs; ++k) {
        mn_proto_msg_t m = sample(MN_MSG_HOST_STOP, seqs[k]), got[1];
        uint8_t out[MN_PROTO_MAX_ENCODED];
        size_t n;
        int cnt = 0;
        assert_int_equal(mn_proto_encode(&m, out, sizeof out, &n), MN_OK);
        feed_all(&d, out, n, got, &cnt, 1);
        assert_int_equal(cnt, 1);
        assert_int_equal(got[0].seq, seqs[k]);
    }
    /* lost: 1, 2 (between 0 and 3) and 5..9: 7 frames; the wrap 255 -> 0 is no loss */
    assert_int_equal(d.seq_lost, 7);
}

static void test_encoder_errors(void **state)
{
    (void)state;
    uint8_t out[MN_PROTO_MAX_ENCODED];
    memset(out, 0xAA, sizeof out);
    size_t n = 12345;
    mn_proto_msg_t m = sample(MN_MSG_SLAVE_SETPOINT, 1);
    assert_int_equal(mn_proto_encode(NULL, out, sizeof out, &n), MN_ERR_NULL);
    assert_int_equal(mn_proto_encode(&m, NULL, sizeof out, &n), MN_ERR_NULL);
    assert_int_equal(mn_proto_encode(&m, out, sizeof out, NULL), MN_ERR_NULL);
    m.u.setpoint.w_radps[1] = NAN;
    assert_int_equal(mn_proto_encode(&m, out, sizeof out, &n), MN_ERR_NONFINITE);
    m.u.setpoint.w_radps[1] = 1e39; /* beyond float32 */
    assert_int_equal(mn_proto_encode(&m, out, sizeof out, &n), MN_ERR_RANGE);
    m = sample(MN_MSG_HOST_SET_WAYPOINTS, 1);
    m.u.waypoints.count = 0;
    assert_int_equal(mn_proto_encode(&m, out, sizeof out, &n), MN_ERR_RANGE);
    m.u.waypoints.count = 17;
    assert_int_equal(mn_proto_encode(&m, out, sizeof out, &n), MN_ERR_RANGE);
    m.u.waypoints.count = 3;
    m.u.waypoints.wp[2].theta_rad = -INFINITY;
    assert_int_equal(mn_proto_encode(&m, out, sizeof out, &n), MN_ERR_NONFINITE);
    m = sample(MN_MSG_HOST_STOP, 1);
    m.type = 0x55;
    assert_int_equal(mn_proto_encode(&m, out, sizeof out, &n), MN_ERR_RANGE);
    /* capacity: STOP needs 6 raw + 1 code + 1 delimiter = 8 bytes worst case */
    m = sample(MN_MSG_HOST_STOP, 1);
    assert_int_equal(mn_proto_encode(&m, out, 7, &n), MN_ERR_OVERFLOW);
    for (size_t i = 0; i < sizeof out; ++i) {
        assert_int_equal(out[i], 0xAA);
    }
    assert_int_equal(n, 12345);
    assert_int_equal(mn_proto_encode(&m, out, 8, &n), MN_OK);
    assert_true(n <= 8);
}

/* Every single-byte substitution of an encoded frame (all 255 other values at every position,
 * the delimiter included) either is rejected or, never, decodes to a different message. */
static void test_single_byte_corruption_exhaustive(void **state)
{
    (void)state;
    const uint8_t types[] = {MN_MSG_SLAVE_STATUS, MN_MSG_MASTER_TELEMETRY, MN_MSG_SLAVE_SETPOINT,
                             MN_MSG_SLAVE_SETPOINT_Q};
    for (size_t t = 0; t < sizeof types; ++t) {
        mn_proto_msg_t m = sample(types[t], 77);
        uint8_t out[MN_PROTO_MAX_ENCODED], bad[MN_PROTO_MAX_ENCODED + 1];
        size_t n;
        assert_int_equal(mn_proto_encode(&m, out, sizeof out, &n), MN_OK);
        long accepted_different = 0, accepted_same = 0;
        for (size_t pos = 0; pos < n; ++pos) {
            for (int v = 0; v < 256; ++v) {
                if (v == out[pos]) {
                    continue;
                }
                memcpy(bad, out, n);
                bad[pos] = (uint8_t)v;
                bad[n] = 0; /* a delimiter after, in case the original one was replaced */
                mn_proto_decoder_t d;
                mn_proto_decoder_init(&d);
                mn_proto_msg_t got[4];
                int cnt = 0;
                feed_all(&d, bad, n + 1, got, &cnt, 4);
                for (int k = 0; k < cnt; ++k) {
                    if (memcmp(&got[k], &m, sizeof m) == 0) {
                        accepted_same++;
                    } else {
                        accepted_different++;
                    }
                }
            }
        }
        assert_int_equal(accepted_different, 0);
        /* replacing the final delimiter by another value and appending one is the only change
         * that keeps the content: the corrupt byte becomes part of the frame -> rejected too */
        assert_int_equal(accepted_same, 0);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_crc_check_value),
        cmocka_unit_test(test_ref_cobs_published_examples),
        cmocka_unit_test(test_hand_built_frame),
        cmocka_unit_test(test_encode_setpoint_direct),
        cmocka_unit_test(test_setpoint_q_known_answer),
        cmocka_unit_test(test_encode_setpoint_q_direct),
        cmocka_unit_test(test_setpoint_q_length_and_flags),
        cmocka_unit_test(test_health_hand_built),
        cmocka_unit_test(test_round_trip_every_type),
        cmocka_unit_test(test_stream_with_noise),
        cmocka_unit_test(test_rejections),
        cmocka_unit_test(test_sequence_gaps),
        cmocka_unit_test(test_encoder_errors),
        cmocka_unit_test(test_single_byte_corruption_exhaustive),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
