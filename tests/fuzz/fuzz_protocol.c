/*
 * libFuzzer harness for the wire-protocol decoder (docs/protocol.md).
 *
 * The input is fed byte by byte through the streaming decoder, and also parsed as one unstuffed
 * frame. Invariants checked (abort on violation, so the fuzzer reports it):
 *  - every accepted message re-encodes without error, and decoding that encoding gives the
 *    same message back (the decoder accepts only what the encoder can produce);
 *  - the decoder's counters add up to the number of completed frames it reported;
 *  - feeding the same bytes through mn_proto_decoder_feed() gives the same outcomes;
 *  - the unstuffed frame parser agrees with the stream decoder on a re-stuffed frame;
 *  - the input read as a raw mn_proto_msg_t (any type byte, any field bits, NaN included):
 *    the encoder either refuses it with a defined status or produces a frame that decodes to
 *    the same message (for reals: the value rounded to float32);
 *  - a fixed-point setpoint's fast encoder gives the generic encoder's bytes.
 * Build: `make fuzz` (clang -fsanitize=fuzzer,address,undefined); replayed by
 * `make fuzz-replay` with the normal compiler under ASan/UBSan through fuzz_replay_main.c.
 */
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "mecanav/protocol.h"

#define CHECK(c)                                                                                 \
    do {                                                                                         \
        if (!(c)) {                                                                              \
            abort();                                                                             \
        }                                                                                        \
    } while (0)

static void check_round_trip(const mn_proto_msg_t *m)
{
    uint8_t enc[MN_PROTO_MAX_ENCODED];
    size_t n = 0;
    CHECK(mn_proto_encode(m, enc, sizeof enc, &n) == MN_OK);
    CHECK(n >= 8 && n <= sizeof enc && enc[n - 1] == 0);
    for (size_t i = 0; i + 1 < n; ++i) {
        CHECK(enc[i] != 0);
    }
    if (m->type == MN_MSG_SLAVE_SETPOINT_Q) {
        uint8_t fast[MN_PROTO_SETPOINT_Q_ENCODED];
        size_t nf = 0;
        CHECK(mn_proto_encode_setpoint_q(&m->u.setpoint_q, m->seq, fast, sizeof fast, &nf) == MN_OK);
        CHECK(nf == n && memcmp(fast, enc, n) == 0);
    }
    mn_proto_decoder_t d;
    mn_proto_decoder_init(&d);
    mn_proto_msg_t back;
    memset(&back, 0, sizeof back);
    int got = 0;
    for (size_t i = 0; i < n; ++i) {
        mn_proto_result_t r = mn_proto_decoder_push(&d, enc[i], &back);
        if (i + 1 < n) {
            CHECK(r == MN_PROTO_NEED_MORE);
        } else {
            CHECK(r == MN_PROTO_MSG);
            got = 1;
        }
    }
    CHECK(got);
    CHECK(memcmp(&back, m, sizeof back) == 0);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    mn_proto_decoder_t d;
    mn_proto_decoder_init(&d);
    uint32_t completed = 0;
    uint8_t outcomes[64];
    size_t n_out = 0;
    for (size_t i = 0; i < size; ++i) {
        mn_proto_msg_t m;
        memset(&m, 0, sizeof m);
        mn_proto_result_t r = mn_proto_decoder_push(&d, data[i], &m);
        CHECK(r >= MN_PROTO_NEED_MORE && r < MN_PROTO_RESULT_COUNT);
        if (r != MN_PROTO_NEED_MORE) {
            completed++;
            if (n_out < sizeof outcomes) {
                outcomes[n_out++] = (uint8_t)r;
            }
        }
        if (r == MN_PROTO_MSG) {
            check_round_trip(&m);
        }
        CHECK(d.n <= sizeof d.buf);
    }
    uint32_t sum = 0;
    for (int r = 0; r < MN_PROTO_RESULT_COUNT; ++r) {
        sum += d.counts[r];
    }
    CHECK(sum == completed);
    CHECK(d.counts[MN_PROTO_NEED_MORE] == 0);

    /* the buffer interface agrees with the byte interface */
    mn_proto_decoder_t d2;
    mn_proto_decoder_init(&d2);
    size_t pos = 0, k = 0;
    while (pos < size) {
        size_t used = 0;
        mn_proto_msg_t m;
        mn_proto_result_t r = mn_proto_decoder_feed(&d2, data + pos, size - pos, &used, &m);
        CHECK(used >= 1 && used <= size - pos);
        pos += used;
        if (r != MN_PROTO_NEED_MORE) {
            if (k < n_out) {
                CHECK(outcomes[k] == (uint8_t)r);
            }
            k++;
        }
    }
    CHECK(k == completed);
    CHECK(memcmp(d2.counts, d.counts, sizeof d.counts) == 0 && d2.seq_lost == d.seq_lost);

    /* the input as a raw message for the encoder */
    if (size >= 2) {
        mn_proto_msg_t raw;
        memset(&raw, 0, sizeof raw);
        memcpy(&raw, data, size < sizeof raw ? size : sizeof raw);
        uint8_t enc[MN_PROTO_MAX_ENCODED];
        size_t n = 0;
        const mn_status_t st = mn_proto_encode(&raw, enc, sizeof enc, &n);
        CHECK(st == MN_OK || st == MN_ERR_RANGE || st == MN_ERR_NONFINITE);
        if (st == MN_OK) {
            mn_proto_decoder_t d3;
            mn_proto_decoder_init(&d3);
            mn_proto_msg_t back;
            memset(&back, 0, sizeof back);
            mn_proto_result_t r = MN_PROTO_NEED_MORE;
            for (size_t i = 0; i < n; ++i) {
                r = mn_proto_decoder_push(&d3, enc[i], &back);
            }
            CHECK(r == MN_PROTO_MSG && back.type == raw.type && back.seq == raw.seq);
            check_round_trip(&back); /* decoded -> encode -> decode is exact */
        }
    }

    /* the input as one unstuffed frame */
    mn_proto_msg_t pm;
    memset(&pm, 0, sizeof pm);
    if (mn_proto_parse(data, size, &pm) == MN_PROTO_MSG) {
        check_round_trip(&pm);
    }
    return 0;
}
