/*
 * firmware/common/fwlink.h - one protocol link (a UART) of the firmware: the core's streaming
 * decoder plus the sender's sequence counter. The framing, CRC and messages are the core's
 * (core/include/mecanav/protocol.h, docs/protocol.md); this only pairs decoder and encoder per
 * link. Portable C: the simavr harness uses it for its side of the links too.
 */
#ifndef FW_FWLINK_H
#define FW_FWLINK_H

#include <stdbool.h>
#include <stdint.h>

#include "mecanav/protocol.h"

typedef struct fw_link {
    mn_proto_decoder_t dec;
    uint8_t tx_seq;       /* sequence number of the next frame sent */
    uint16_t rejected;    /* frames rejected by the decoder since init */
} fw_link_t;

/* A frame of n bytes encoded with status st: counted (the next frame takes the next seq) and its
 * length returned, or 0 if it failed. */
static inline uint8_t fw_link_sent(fw_link_t *link, mn_status_t st, size_t n)
{
    if (st != MN_OK || n > 255u) {
        return 0;
    }
    link->tx_seq++;
    return (uint8_t)n;
}

/* Empty decoder, counters zero, first frame sent with seq 0. */
void fw_link_init(fw_link_t *link);

/* Encode msg (type and payload set by the caller; seq is taken from the link) into out, capacity
 * cap. Returns the bytes written including the delimiter, 0 on an encoding error (nothing sent). */
uint8_t fw_link_encode(fw_link_t *link, mn_proto_msg_t *msg, uint8_t *out, uint8_t cap);

/* The master's per-tick setpoint frame (mn_proto_encode_setpoint_q: the bytes of fw_link_encode
 * of a MN_MSG_SLAVE_SETPOINT_Q message, without the generic dispatch). Same return. Inline: a
 * call layer less on the position loop. */
static inline uint8_t fw_link_encode_setpoint_q(fw_link_t *link, const mn_msg_slave_setpoint_q_t *sp, uint8_t *out,
                                                uint8_t cap)
{
    size_t n = 0;
    const mn_status_t st = mn_proto_encode_setpoint_q(sp, link->tx_seq, out, cap, &n); /* before n is read */
    return fw_link_sent(link, st, n);
}

/* Feed one received byte. MN_PROTO_MSG: *msg holds a valid message. A rejection (any result
 * >= MN_PROTO_ERR_COBS) also increments link->rejected (saturating at UINT16_MAX). */
mn_proto_result_t fw_link_push(fw_link_t *link, uint8_t byte, mn_proto_msg_t *msg);

#endif /* FW_FWLINK_H */
