/*
 * sil_wire.h - private: the two master<->slave messages as bytes on the UART.
 *
 * The SIL sends the frames of the wire protocol so that the byte timing of a link is the real
 * one. setpoint: master -> slave, two wheel values (rad/s or duty) and a command kind;
 * status: slave -> master, two cumulative counts (latched at the slave's RPM tick), two
 * measured speeds and two duties.
 */
#ifndef MECANAV_SIL_WIRE_H
#define MECANAV_SIL_WIRE_H

#include "mecanav/sil.h"

typedef struct mns_msg_setpoint {
    uint8_t seq;
    uint8_t cmd_mode; /* mns_cmd_mode_t */
    double value[2];  /* rad/s (MNS_CMD_SPEED) or duty -1..1 (MNS_CMD_DUTY) */
} mns_msg_setpoint_t;

typedef struct mns_msg_status {
    uint8_t seq;
    int32_t counts[2];
    double meas_radps[2];
    double duty[2];
} mns_msg_status_t;

/* Encode into buf (cap bytes); *len = frame length including the delimiter. */
mn_status_t mns_wire_encode_setpoint(const mns_msg_setpoint_t *m, uint8_t *buf, uint16_t cap, uint16_t *len);
mn_status_t mns_wire_decode_setpoint(const uint8_t *buf, uint16_t len, mns_msg_setpoint_t *m);
mn_status_t mns_wire_encode_status(const mns_msg_status_t *m, uint8_t *buf, uint16_t cap, uint16_t *len);
mn_status_t mns_wire_decode_status(const uint8_t *buf, uint16_t len, mns_msg_status_t *m);

#endif /* MECANAV_SIL_WIRE_H */
