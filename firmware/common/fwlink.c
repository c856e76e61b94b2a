/* firmware/common/fwlink.c - see fwlink.h. */
#include "fwlink.h"

void fw_link_init(fw_link_t *link)
{
    (void)mn_proto_decoder_init(&link->dec);
    link->tx_seq = 0;
    link->rejected = 0;
}

uint8_t fw_link_encode(fw_link_t *link, mn_proto_msg_t *msg, uint8_t *out, uint8_t cap)
{
    size_t n = 0;
    msg->seq = link->tx_seq;
    const mn_status_t st = mn_proto_encode(msg, out, cap, &n); /* before n is read */
    return fw_link_sent(link, st, n);
}



mn_proto_result_t fw_link_push(fw_link_t *link, uint8_t byte, mn_proto_msg_t *msg)
{
    mn_proto_result_t r = mn_proto_decoder_push(&link->dec, byte, msg);
    if (r >= MN_PROTO_ERR_COBS && link->rejected < UINT16_MAX) {
        link->rejected++;
    }
    return r;
}
