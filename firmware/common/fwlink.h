/*
 * firmware/common/fwlink.h - the firmware's view of the wire protocol (master <-> slaves,
 * host <-> master): plain message structs and one encoder/decoder pair per link.
 *
 * This module only adapts the core's protocol (core/include/mecanav/protocol.h: COBS framing,
 * CRC-16, sequence numbers, versioned message types) to the structs the two firmwares use; it
 * adds no framing of its own. It is portable C: the simavr test harnesses compile it for the
 * host to talk to the firmware with exactly the same code.
 */
#ifndef FW_FWLINK_H
#define FW_FWLINK_H

#include <stdbool.h>
#include <stdint.h>

#include "mecanav/mn_types.h"

enum {
    FW_LINK_MAX_FRAME = 64, /* master<->slave: bytes of one encoded frame incl. delimiter, bound */
    FW_HOST_MAX_FRAME = 96  /* host<->master */
};

/* Master -> slave, once per position-loop tick. */
typedef struct fw_setpoint {
    mn_real_t wheel_radps[2]; /* motor 0 and motor 1 wheel-speed setpoints, rad/s of the wheel */
    uint8_t enable;           /* 0: brake both motors; 1: run the RPM loops */
} fw_setpoint_t;

/* Slave fault bits (fw_status_t.faults). */
enum {
    FW_SLV_FAULT_LINK = 0x01,    /* link watchdog: no setpoint for FW_SLV_LINK_TIMEOUT_MS, braked */
    FW_SLV_FAULT_THERM0 = 0x02,  /* motor 0 driver thermal flag */
    FW_SLV_FAULT_THERM1 = 0x04,  /* motor 1 driver thermal flag */
    FW_SLV_FAULT_OVERRUN = 0x08, /* an RPM-loop tick overran since the last status */
    FW_SLV_FAULT_RX = 0x10       /* UART bytes lost or frames rejected since the last status */
};

/* Slave -> master, one answer per setpoint frame. */
typedef struct fw_status {
    int32_t counts[2];        /* cumulative encoder counts (x2 decoding), motor 0 and 1 */
    mn_real_t wheel_radps[2]; /* measured wheel speeds */
    mn_real_t duty[2];        /* motor commands -1..1 */
    uint8_t faults;           /* FW_SLV_FAULT_* */
} fw_status_t;

/* Host -> master commands. */
typedef enum fw_host_kind {
    FW_HOST_GOAL = 1,     /* go to pose (x, y, theta): replaces the path, starts at once */
    FW_HOST_WAYPOINT = 2, /* waypoint `index` of a path of `count` (x, y, theta); the path starts
                             when the last one (index = count - 1) has arrived */
    FW_HOST_START = 3,    /* (re)start the stored path from the current pose */
    FW_HOST_STOP = 4,     /* stop now: zero setpoints, motors braked by the slaves */
    FW_HOST_ODOM_MODE = 5 /* select the odometry mode (mn_odom_mode_t in `index`) */
} fw_host_kind_t;

typedef struct fw_host_cmd {
    uint8_t kind; /* fw_host_kind_t */
    uint8_t index;
    uint8_t count;
    mn_real_t x_m, y_m, theta_rad;
} fw_host_cmd_t;

/* Master fault bits (fw_telemetry_t.faults). */
enum {
    FW_MST_FAULT_GYRO = 0x0001,     /* last gyro frame rejected (parity/status/fault): wheels only */
    FW_MST_FAULT_GYRO_DEAD = 0x0002, /* >= 10 gyro frames rejected in a row */
    FW_MST_FAULT_SLAVE0 = 0x0004,   /* no status from slave 0 for 50 ms: stopped */
    FW_MST_FAULT_SLAVE1 = 0x0008,
    FW_MST_FAULT_OVERRUN = 0x0010,  /* a position-loop tick overran since the last telemetry */
    FW_MST_FAULT_SLAVE_HW = 0x0020  /* a slave reported a fault (thermal, link, rx) */
};

/* Master -> host, FW_MST_TELEMETRY_DIV position-loop ticks apart. */
typedef struct fw_telemetry {
    mn_real_t x_m, y_m, theta_rad;          /* odometry pose, field frame */
    mn_real_t vx_mps, vy_mps, omega_radps;  /* chassis speeds (robot frame) from odometry */
    mn_real_t gyro_radps;                   /* last accepted gyro rate */
    mn_real_t wheel_sp_radps[4];            /* setpoints sent, FL FR RL RR */
    mn_real_t wheel_radps[4];               /* measured by the slaves */
    uint16_t faults;                        /* FW_MST_FAULT_* */
    uint16_t overruns;                      /* position-loop overruns since boot */
    uint16_t loop_us_max;                   /* longest loop iteration since the last telemetry */
    uint16_t gyro_rejects;                  /* gyro frames rejected since boot */
    uint8_t odom_mode;                      /* mn_odom_mode_t in use */
    uint8_t posctl_mode;                    /* mn_posctl_mode_t */
    int8_t slip_wheel;                      /* odometry's named slipping wheel, -1 */
    uint8_t target_index;                   /* current waypoint */
} fw_telemetry_t;

/* Result of feeding one received byte. */
typedef enum fw_link_result {
    FW_LINK_NONE = 0,  /* frame not complete yet */
    FW_LINK_MSG = 1,   /* a valid frame of the expected type: the message was written */
    FW_LINK_ERROR = 2, /* a frame was rejected (CRC, length, version, unknown type) */
    FW_LINK_OTHER = 3  /* a valid frame of another type (ignored) */
} fw_link_result_t;

/* Per-link state: receive buffer of the frame in progress, sequence numbers, error count. */
typedef struct fw_link_rx {
    uint8_t buf[FW_HOST_MAX_FRAME];
    uint8_t len;
    bool overflow;
    uint8_t tx_seq;     /* sequence number of the next frame sent */
    uint8_t rx_seq;     /* sequence number of the last frame accepted */
    uint16_t errors;    /* frames rejected */
    uint16_t seq_gaps;  /* accepted frames whose sequence number skipped (frames lost) */
} fw_link_rx_t;

void fw_link_rx_init(fw_link_rx_t *link);

/* Encoders: write one complete frame (with delimiter) into out (capacity cap); return its length,
 * 0 when it does not fit. Each call takes the link's next sequence number. */
uint8_t fw_link_encode_setpoint(fw_link_rx_t *link, const fw_setpoint_t *msg, uint8_t *out, uint8_t cap);
uint8_t fw_link_encode_status(fw_link_rx_t *link, const fw_status_t *msg, uint8_t *out, uint8_t cap);

/* Streaming decoders: feed one byte; FW_LINK_MSG when a valid message of that type completed. */
fw_link_result_t fw_link_feed_setpoint(fw_link_rx_t *link, uint8_t byte, fw_setpoint_t *msg);
fw_link_result_t fw_link_feed_status(fw_link_rx_t *link, uint8_t byte, fw_status_t *msg);

/* Host link: same state type (its buffer holds the longest host frame). */
typedef fw_link_rx_t fw_host_link_t;

void fw_host_init(fw_host_link_t *link);
uint8_t fw_link_encode_host_cmd(fw_host_link_t *link, const fw_host_cmd_t *msg, uint8_t *out, uint8_t cap);
uint8_t fw_link_encode_telemetry(fw_host_link_t *link, const fw_telemetry_t *msg, uint8_t *out, uint8_t cap);
fw_link_result_t fw_link_feed_host_cmd(fw_host_link_t *link, uint8_t byte, fw_host_cmd_t *msg);
fw_link_result_t fw_link_feed_telemetry(fw_host_link_t *link, uint8_t byte, fw_telemetry_t *msg);

#endif /* FW_FWLINK_H */
