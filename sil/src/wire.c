/*
 * wire.c - the SIL's master<->slave frames through the core's wire protocol (sil_wire.h).
 */
#include <string.h>

#include "sil_wire.h"

static mn_status_t encode(const mn_proto_msg_t *msg, uint8_t *buf, uint16_t cap, uint16_t *len)
{
    size_t n = 0;
    mn_status_t st = mn_proto_encode(msg, buf, cap, &n);
    if (st == MN_OK) {
        *len = (uint16_t)n;
    }
    return st;
}

mn_status_t mns_wire_encode_setpoint(const mns_msg_setpoint_t *m, uint8_t *buf, uint16_t cap, uint16_t *len)
{
    if (m == NULL || buf == NULL || len == NULL) {
        return MN_ERR_NULL;
    }
    mn_proto_msg_t msg;
    memset(&msg, 0, sizeof msg);
    msg.type = MN_MSG_SLAVE_SETPOINT;
    msg.seq = m->seq;
    msg.u.setpoint.w_radps[0] = (mn_real_t)m->value[0];
    msg.u.setpoint.w_radps[1] = (mn_real_t)m->value[1];
    switch (m->cmd_mode) {
    case MNS_CMD_SPEED:
        msg.u.setpoint.flags = MN_SETPOINT_ENABLE;
        break;
    case MNS_CMD_DUTY:
        msg.u.setpoint.flags = (uint8_t)(MN_SETPOINT_ENABLE | MNS_SETPOINT_DUTY);
        break;
    default:
        msg.u.setpoint.flags = MN_SETPOINT_BRAKE;
        break;
    }
    return encode(&msg, buf, cap, len);
}

mn_status_t mns_wire_encode_status(const mns_msg_status_t *m, uint8_t *buf, uint16_t cap, uint16_t *len)
{
    if (m == NULL || buf == NULL || len == NULL) {
        return MN_ERR_NULL;
    }
    mn_proto_msg_t msg;
    memset(&msg, 0, sizeof msg);
    msg.type = MN_MSG_SLAVE_STATUS;
    msg.seq = m->seq;
    for (int k = 0; k < 2; k++) {
        msg.u.status.counts[k] = m->counts[k];
        msg.u.status.speed_radps[k] = (mn_real_t)m->meas_radps[k];
        msg.u.status.command[k] = (mn_real_t)m->duty[k];
    }
    msg.u.status.ack_seq = m->ack_seq;
    msg.u.status.faults = m->faults;
    return encode(&msg, buf, cap, len);
}

/* Push the frame's bytes (the last one, the delimiter, completes it) and accept only a message
 * of the expected type: MN_ERR_CRC for a CRC mismatch, MN_ERR_FRAME for anything else. */
static mn_status_t decode_frame(mn_proto_decoder_t *dec, const uint8_t *buf, uint16_t len, uint8_t type,
                                mn_proto_msg_t *msg)
{
    mn_proto_result_t r = MN_PROTO_NEED_MORE;
    for (uint16_t i = 0; i < len; i++) {
        r = mn_proto_decoder_push(dec, buf[i], msg);
    }
    if (r == MN_PROTO_ERR_CRC) {
        return MN_ERR_CRC;
    }
    if (r != MN_PROTO_MSG || msg->type != type) {
        return MN_ERR_FRAME;
    }
    return MN_OK;
}

mn_status_t mns_wire_decode_setpoint(mn_proto_decoder_t *dec, const uint8_t *buf, uint16_t len, mns_msg_setpoint_t *m)
{
    if (dec == NULL || buf == NULL || m == NULL) {
        return MN_ERR_NULL;
    }
    mn_proto_msg_t msg;
    mn_status_t st = decode_frame(dec, buf, len, MN_MSG_SLAVE_SETPOINT, &msg);
    if (st != MN_OK) {
        return st;
    }
    m->seq = msg.seq;
    m->value[0] = msg.u.setpoint.w_radps[0];
    m->value[1] = msg.u.setpoint.w_radps[1];
    uint8_t f = msg.u.setpoint.flags;
    m->cmd_mode = (f & MN_SETPOINT_BRAKE) || !(f & MN_SETPOINT_ENABLE) ? MNS_CMD_BRAKE
                  : (f & MNS_SETPOINT_DUTY)                         ? MNS_CMD_DUTY
                                                                    : MNS_CMD_SPEED;
    return MN_OK;
}

mn_status_t mns_wire_decode_status(mn_proto_decoder_t *dec, const uint8_t *buf, uint16_t len, mns_msg_status_t *m)
{
    if (dec == NULL || buf == NULL || m == NULL) {
        return MN_ERR_NULL;
    }
    mn_proto_msg_t msg;
    mn_status_t st = decode_frame(dec, buf, len, MN_MSG_SLAVE_STATUS, &msg);
    if (st != MN_OK) {
        return st;
    }
    m->seq = msg.seq;
    m->ack_seq = msg.u.status.ack_seq;
    m->faults = msg.u.status.faults;
    for (int k = 0; k < 2; k++) {
        m->counts[k] = msg.u.status.counts[k];
        m->meas_radps[k] = msg.u.status.speed_radps[k];
        m->duty[k] = msg.u.status.command[k];
    }
    return MN_OK;
}
