/*
 * sil_wire.h - private: the two master<->slave messages as the bytes of the wire protocol.
 *
 * Frames are those of core/include/mecanav/protocol.h (MN_MSG_SLAVE_SETPOINT and
 * MN_MSG_SLAVE_STATUS: COBS, CRC-16, float32 payload), so that each link's byte timing is the
 * real one and the receivers run the core's streaming decoder. The protocol's setpoint carries
 * wheel speeds for the slave's RPM loop; the single loop and the open loop command duties
 * instead, which the SIL marks with flag bit MNS_SETPOINT_DUTY (a SIL extension of the flags;
 * the firmware would need the same bit for a single-loop build).
 */
#ifndef MECANAV_SIL_WIRE_H
#define MECANAV_SIL_WIRE_H

#include "mecanav/protocol.h"
#include "mecanav/sil.h"

enum { MNS_SETPOINT_DUTY = 1u << 7 }; /* the two values are duties -1..1, applied as they are */

typedef struct mns_msg_setpoint {
    uint8_t seq;
    uint8_t cmd_mode; /* mns_cmd_mode_t */
    double value[2];  /* rad/s (MNS_CMD_SPEED) or duty -1..1 (MNS_CMD_DUTY) */
} mns_msg_setpoint_t;

typedef struct mns_msg_status {
    uint8_t seq;
    uint8_t ack_seq;
    int32_t counts[2];
    double meas_radps[2];
    double duty[2];
    uint8_t faults; /* MN_FAULT_*: the SIL's slaves report MN_FAULT_SLIP (traction control) */
} mns_msg_status_t;

/* Encode into buf (cap bytes); *len = frame length including the delimiter. */
mn_status_t mns_wire_encode_setpoint(const mns_msg_setpoint_t *m, uint8_t *buf, uint16_t cap, uint16_t *len);
mn_status_t mns_wire_encode_status(const mns_msg_status_t *m, uint8_t *buf, uint16_t cap, uint16_t *len);
/* Feed one received frame through the receiver's streaming decoder; MN_OK with *m filled when it
 * held the expected message, MN_ERR_FRAME / MN_ERR_CRC otherwise (counted by the decoder). */
mn_status_t mns_wire_decode_setpoint(mn_proto_decoder_t *dec, const uint8_t *buf, uint16_t len, mns_msg_setpoint_t *m);
mn_status_t mns_wire_decode_status(mn_proto_decoder_t *dec, const uint8_t *buf, uint16_t len, mns_msg_status_t *m);

#endif /* MECANAV_SIL_WIRE_H */
