/*
 * mecanav/protocol.h - wire protocol master <-> slave and host <-> master (docs/protocol.md).
 *
 * Frame before byte stuffing (all multi-byte fields little-endian, reals as IEEE-754 float32):
 *
 *   | version | type | seq | len | payload (len bytes) | crc_hi | crc_lo |
 *
 * CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, xorout 0; check value 0x29B1 for
 * "123456789") over version..payload, sent most significant byte first. The frame is then COBS
 * encoded (no 0x00 inside) and terminated by one 0x00 delimiter.
 *
 * The streaming decoder takes one byte at a time into a fixed buffer (no heap) and, at each
 * delimiter, reports either a message or why the frame was rejected (COBS structure, too long,
 * too short, CRC, version, unknown type, wrong length for the type, a non-finite real or an
 * out-of-range field); it counts every outcome and the frames lost according to the sequence
 * numbers. An empty frame (two delimiters in a row) is ignored: a sender may start with 0x00
 * to resynchronise.
 */
#ifndef MECANAV_PROTOCOL_H
#define MECANAV_PROTOCOL_H

#include "mecanav/kinematics.h"
#include "mecanav/mn_types.h"
#include "mecanav/pose.h"

enum {
    MN_PROTO_VERSION = 1,
    MN_PROTO_HEADER_LEN = 4,   /* version, type, seq, len */
    MN_PROTO_CRC_LEN = 2,
    MN_PROTO_MAX_WAYPOINTS = 16,
    MN_PROTO_MAX_PAYLOAD = 1 + 12 * 16, /* set-waypoints with 16 poses */
    MN_PROTO_MAX_FRAME = 4 + (1 + 12 * 16) + 2,
    /* worst-case encoded frame: COBS adds one byte per 254 plus one, then the delimiter */
    MN_PROTO_MAX_ENCODED = (4 + (1 + 12 * 16) + 2) + (4 + (1 + 12 * 16) + 2) / 254 + 2
};

/* Message types of protocol version 1. 0x0_: master <-> slave, 0x1_: host -> master,
 * 0x2_: master -> host. New types may be added to version 1 (a decoder that predates one rejects
 * its frames as MN_PROTO_ERR_TYPE and is otherwise unaffected); changing an existing type's
 * payload needs a new version. */
typedef enum mn_proto_type {
    MN_MSG_SLAVE_SETPOINT = 0x01,    /* master -> slave, 9 B */
    MN_MSG_SLAVE_STATUS = 0x02,      /* slave -> master, 26 B */
    MN_MSG_SLAVE_SETPOINT_Q = 0x03,  /* master -> slave, 5 B; added to version 1 (docs/protocol.md) */
    MN_MSG_HOST_SET_GOAL = 0x10,     /* 12 B */
    MN_MSG_HOST_SET_WAYPOINTS = 0x11, /* 1 + 12 n B, n = 1..16 */
    MN_MSG_HOST_START = 0x12,        /* 1 B */
    MN_MSG_HOST_STOP = 0x13,         /* 0 B */
    MN_MSG_HOST_SET_TELEMETRY = 0x14, /* 2 B */
    MN_MSG_HOST_SET_LIMITS = 0x15,   /* 16 B; added to version 1 (docs/protocol.md) */
    MN_MSG_MASTER_ACK = 0x20,        /* 3 B */
    MN_MSG_MASTER_TELEMETRY = 0x21,  /* 68 B */
    MN_MSG_MASTER_REFERENCE = 0x22,  /* 16 B; added to version 1 (docs/protocol.md) */
    MN_MSG_MASTER_HEALTH = 0x23      /* 21 B; added to version 1 (docs/protocol.md) */
} mn_proto_type_t;

/* Slave setpoint flags. */
enum {
    MN_SETPOINT_ENABLE = 1u << 0,    /* run the RPM loops; clear = coast (PWM 0) */
    MN_SETPOINT_BRAKE = 1u << 1,     /* brake both motors (LMD18200 BRAKE) */
    MN_SETPOINT_RESET_PID = 1u << 2, /* reset both PIDs before applying the setpoints */
    /* added to version 1 (a slave that predates them ignores them): with ENABLE, motor 0 / 1
     * coasts (PWM 0, its PID reset and not run) while the other runs its RPM loop; the master
     * sets it for a wheel whose encoder the odometry flags frozen (its RPM loop would wind up to
     * full duty on a count that does not move) */
    MN_SETPOINT_COAST_M0 = 1u << 3,
    MN_SETPOINT_COAST_M1 = 1u << 4,
    MN_SETPOINT_TRACTION = 1u << 5   /* traction control caps the duties (core traction.h) */
};

/* Slave fault bits. */
enum {
    MN_FAULT_WATCHDOG = 1u << 0,     /* master silent: motors braked */
    MN_FAULT_THERMAL = 1u << 1,      /* LMD18200 thermal flag */
    MN_FAULT_OVERCURRENT = 1u << 2,
    MN_FAULT_LOOP_OVERRUN = 1u << 3, /* the RPM loop missed its period */
    MN_FAULT_BAD_FRAME = 1u << 4,    /* a frame from the master was rejected since the last status */
    MN_FAULT_ENCODER = 1u << 5,      /* impossible quadrature transition seen */
    MN_FAULT_SLIP = 1u << 6          /* traction control saw a wheel slip (core traction.h) */
};

/* Telemetry flags. */
enum {
    MN_TELEM_ARRIVED = 1u << 0,
    MN_TELEM_LOOP_OVERRUN = 1u << 1,
    MN_TELEM_GYRO_FAULT = 1u << 2,
    MN_TELEM_SLAVE_FAULT = 1u << 3,
    MN_TELEM_SLAVE_TIMEOUT = 1u << 4,
    MN_TELEM_GYRO_CAL = 1u << 5      /* start-up gyro bias calibration not done: START refused */
};

typedef struct mn_msg_slave_setpoint {
    mn_real_t w_radps[2];  /* wheel speed setpoints of the slave's two motors */
    uint8_t flags;         /* MN_SETPOINT_* */
} mn_msg_slave_setpoint_t;

/* The same setpoint in fixed point: the master's per-tick frame without floats (no conversion
 * of its integer wheel speeds to float, 4 bytes less to CRC and stuff). Every int16 value is
 * valid (+-128 rad/s); the flags mean and are checked exactly as in mn_msg_slave_setpoint_t. */
typedef struct mn_msg_slave_setpoint_q {
    int16_t w_q8radps[2];  /* wheel speed setpoints in 2^-8 rad/s */
    uint8_t flags;         /* MN_SETPOINT_* */
} mn_msg_slave_setpoint_q_t;

typedef struct mn_msg_slave_status {
    int32_t counts[2];       /* cumulative encoder counts (wrap around) */
    mn_real_t speed_radps[2];  /* measured wheel speeds */
    mn_real_t command[2];    /* motor commands, PID output units (duty -1..1) */
    uint8_t faults;          /* MN_FAULT_* */
    uint8_t ack_seq;         /* seq of the last setpoint frame applied */
} mn_msg_slave_status_t;

typedef struct mn_msg_set_goal {
    mn_pose2d_t goal;
} mn_msg_set_goal_t;

typedef struct mn_msg_set_waypoints {
    uint8_t count;           /* 1..MN_PROTO_MAX_WAYPOINTS */
    mn_pose2d_t wp[16];
} mn_msg_set_waypoints_t;

/* START's odom_mode byte: the mn_odom_mode_t in bits 0-6, MN_START_TRACTION in bit 7 (the master
 * then sets MN_SETPOINT_TRACTION in its setpoint frames: the slaves' traction control, core
 * traction.h). A master that predates the bit refuses the byte as an unknown mode. */
enum { MN_START_TRACTION = 1u << 7, MN_START_ODOM_MODE_MASK = 0x7Fu };

typedef struct mn_msg_start {
    uint8_t odom_mode;       /* mn_odom_mode_t the master should use (checked by the master) | MN_START_TRACTION */
} mn_msg_start_t;

typedef struct mn_msg_set_telemetry {
    uint16_t period_ms;      /* 0 = telemetry off */
} mn_msg_set_telemetry_t;

typedef struct mn_msg_set_limits {  /* the position controller's limits (mn_posctl_config_t), > 0 */
    mn_real_t vmax_mps;
    mn_real_t amax_mps2;
    mn_real_t omega_max_radps;
    mn_real_t alpha_max_radps2;
} mn_msg_set_limits_t;

typedef struct mn_msg_ack {
    uint8_t acked_seq;
    uint8_t acked_type;
    uint8_t status;          /* mn_status_t of the command */
} mn_msg_ack_t;

typedef struct mn_msg_telemetry {
    uint32_t t_ms;
    mn_pose2d_t pose;
    mn_chassis_speeds_t chassis;     /* robot-frame command */
    mn_real_t wheel_set_radps[4];    /* FL, FR, RL, RR */
    mn_real_t wheel_meas_radps[4];
    mn_real_t gyro_radps;
    uint8_t slip_mask;               /* bit i: wheel i judged slipping */
    uint8_t posctl_mode;             /* mn_posctl_mode_t */
    uint8_t target_index;
    uint8_t flags;                   /* MN_TELEM_* */
} mn_msg_telemetry_t;

/* The position controller's reference, sent right after each telemetry frame while a path is
 * active (same t_ms): the point of the current segment at the estimate's along-track position,
 * with the heading of the segment's end waypoint. */
typedef struct mn_msg_reference {
    uint32_t t_ms;                   /* t_ms of the telemetry frame it belongs to */
    mn_pose2d_t ref;
} mn_msg_reference_t;

/* What the master refuses START for (MASTER_HEALTH start_block / last_refusal; the ACK's status
 * is MN_ERR_STATE for each). */
typedef enum mn_start_block {
    MN_START_OK = 0,            /* a START would be accepted (or none was refused) */
    MN_START_NO_SLAVES = 1,     /* a slave has not answered yet, or is lost */
    MN_START_NO_PATH = 2,       /* no goal or waypoints received */
    MN_START_GYRO_CAL = 3,      /* start-up gyro calibration still collecting readings */
    MN_START_GYRO_BAD_RATE = 4, /* too many rejected gyro frames (calibration window or last 100 frames) */
    MN_START_GYRO_DEAD = 5      /* the gyro's frames rejected in a row: no gyro */
} mn_start_block_t;

/* The master's health: gyro frame counts and rate, why START is refused, slave link losses. Sent
 * every few telemetry frames and right after the ACK of a refused START. Integers only. */
typedef struct mn_msg_health {
    uint32_t t_ms;
    uint16_t gyro_ok;           /* gyro frames accepted since boot (wraps) */
    uint16_t gyro_bad;          /* gyro frames rejected or missing since boot (wraps) */
    uint16_t gyro_bad_permille; /* rejected share of the last 100 frames (calibrating: of its window) */
    uint8_t start_block;        /* mn_start_block_t: what a START would be refused for now */
    uint8_t last_refusal;       /* mn_start_block_t of the last refused START (0: none refused) */
    uint16_t slave_missed[2];   /* ticks without a status frame from slave 0 / 1 (since boot, wraps) */
    uint16_t slave_rejects[2];  /* frames rejected on slave link 0 / 1 (since boot, wraps) */
    uint8_t frozen_mask;        /* wheels whose encoder the odometry flags frozen (left out) */
} mn_msg_health_t;

/* One message: type, sequence number and the payload for that type. */
typedef struct mn_proto_msg {
    uint8_t type;            /* mn_proto_type_t */
    uint8_t seq;
    union {
        mn_msg_slave_setpoint_t setpoint;
        mn_msg_slave_setpoint_q_t setpoint_q;
        mn_msg_slave_status_t status;
        mn_msg_set_goal_t set_goal;
        mn_msg_set_waypoints_t waypoints;
        mn_msg_start_t start;
        mn_msg_set_telemetry_t telemetry_cfg;
        mn_msg_set_limits_t limits;
        mn_msg_ack_t ack;
        mn_msg_telemetry_t telemetry;
        mn_msg_reference_t reference;
        mn_msg_health_t health;
    } u;
} mn_proto_msg_t;

/* Outcome of feeding the decoder. Values from MN_PROTO_ERR_COBS on are rejections. */
typedef enum mn_proto_result {
    MN_PROTO_NEED_MORE = 0,    /* inside a frame (or an ignored empty frame) */
    MN_PROTO_MSG = 1,          /* a valid message was decoded */
    MN_PROTO_ERR_COBS = 2,     /* delimiter inside a COBS block: truncated or corrupted */
    MN_PROTO_ERR_OVERFLOW = 3, /* longer than MN_PROTO_MAX_FRAME: discarded to the next 0x00 */
    MN_PROTO_ERR_SHORT = 4,    /* fewer bytes than header + CRC */
    MN_PROTO_ERR_CRC = 5,
    MN_PROTO_ERR_VERSION = 6,
    MN_PROTO_ERR_TYPE = 7,     /* unknown message type for this version */
    MN_PROTO_ERR_LENGTH = 8,   /* len field or payload size wrong for the type */
    MN_PROTO_ERR_VALUE = 9,    /* non-finite real or out-of-range field */
    MN_PROTO_RESULT_COUNT = 10
} mn_proto_result_t;

/* Streaming decoder state. Fixed size, no heap. */
typedef struct mn_proto_decoder {
    /* small fields first: on the AVR they stay within reach of a displacement load */
    uint16_t n;              /* decoded bytes in buf */
    uint16_t crc;            /* running CRC of buf[0..n) */
    uint8_t left;            /* bytes left in the current COBS block */
    uint8_t code;            /* code byte of the current block (0 = none yet) */
    bool overflow;           /* discarding until the next delimiter */
    bool have_seq;
    uint8_t last_seq;
    uint32_t seq_lost;       /* frames missing according to the sequence numbers */
    uint32_t counts[10];     /* MN_PROTO_RESULT_COUNT: outcomes per result (NEED_MORE unused) */
    uint8_t buf[4 + (1 + 12 * 16) + 2]; /* MN_PROTO_MAX_FRAME */
} mn_proto_decoder_t;

/* CRC-16/CCITT-FALSE of n bytes, continuing from crc (start with 0xFFFF). */
uint16_t mn_crc16_ccitt(uint16_t crc, const uint8_t *data, size_t n);

/* Payload length of a message type, or -1 for an unknown type (set-waypoints: for `count`). */
int mn_proto_payload_len(uint8_t type, uint8_t count);

/* Encode msg into out (capacity cap bytes): frame, CRC, COBS and the trailing 0x00.
 * *out_len = bytes written. MN_ERR_NULL; MN_ERR_RANGE for an unknown type, a waypoint count out
 * of 1..16 or a real too large for float32; MN_ERR_NONFINITE for a NaN/inf real; MN_ERR_OVERFLOW
 * if cap is below the worst case for this message's length (MN_PROTO_MAX_ENCODED always
 * suffices). Nothing is written on error. */
mn_status_t mn_proto_encode(const mn_proto_msg_t *msg, uint8_t *out, size_t cap, size_t *out_len);

/* The master's per-tick frame, without the generic dispatch: exactly what mn_proto_encode gives
 * for a MN_MSG_SLAVE_SETPOINT message with this payload and seq (it is the same code), at about
 * half the AVR cycles. Same errors; cap >= MN_PROTO_SETPOINT_ENCODED suffices. */
enum { MN_PROTO_SETPOINT_ENCODED = 4 + 9 + 2 + 2 };
mn_status_t mn_proto_encode_setpoint(const mn_msg_slave_setpoint_t *sp, uint8_t seq, uint8_t *out, size_t cap,
                                     size_t *out_len);

/* The fixed-point per-tick frame: exactly what mn_proto_encode gives for a MN_MSG_SLAVE_SETPOINT_Q
 * message with this payload and seq, with the CRC of the constant version and type bytes
 * precomputed and no dispatch. Every payload is valid: MN_ERR_NULL, MN_ERR_OVERFLOW if cap <
 * MN_PROTO_SETPOINT_Q_ENCODED (the exact encoded size, delimiter included). */
enum { MN_PROTO_SETPOINT_Q_ENCODED = 4 + 5 + 2 + 2 };
mn_status_t mn_proto_encode_setpoint_q(const mn_msg_slave_setpoint_q_t *sp, uint8_t seq, uint8_t *out, size_t cap,
                                       size_t *out_len);

/* Parse an unstuffed frame (version..CRC) into msg. Returns MN_PROTO_MSG or a rejection;
 * msg is written only on MN_PROTO_MSG, and then only its type, seq and the union member of
 * that type (the other union bytes keep their previous content). */
mn_proto_result_t mn_proto_parse(const uint8_t *frame, size_t n, mn_proto_msg_t *msg);

/* Empty decoder, zero counters. */
mn_status_t mn_proto_decoder_init(mn_proto_decoder_t *dec);

/* Feed one received byte. On MN_PROTO_MSG *msg holds the message (written as by
 * mn_proto_parse; not written otherwise). Every outcome other than NEED_MORE is counted in
 * dec->counts. The CRC is computed as the bytes arrive, so the work per byte is even. */
mn_proto_result_t mn_proto_decoder_push(mn_proto_decoder_t *dec, uint8_t byte, mn_proto_msg_t *msg);

/* Feed up to n bytes, stopping after the first byte that completes a frame (a message or a
 * rejection). *consumed = bytes used. Returns that byte's outcome, or NEED_MORE if all n bytes
 * were used without completing a frame. */
mn_proto_result_t mn_proto_decoder_feed(mn_proto_decoder_t *dec, const uint8_t *data, size_t n,
                                        size_t *consumed, mn_proto_msg_t *msg);

/* Short English name of a result ("message", "crc mismatch", ...); never NULL. */
const char *mn_proto_result_str(mn_proto_result_t result);

#endif /* MECANAV_PROTOCOL_H */
