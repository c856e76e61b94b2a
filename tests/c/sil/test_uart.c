/* UART model: byte timing from baud arithmetic (11 bit times per byte), queuing, latency. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <string.h>
#include <math.h>
#include <cmocka.h>

#include "mecanav/sil.h"

/* Independent arithmetic: a frame of n bytes lasts n * 11 / baud seconds; its last bit falls in
 * plant tick ceil(duration * tick_hz). */
static uint64_t expected_ticks(uint32_t baud, uint32_t hz, uint16_t n)
{
    double seconds = (double)n * 11.0 / (double)baud;
    return (uint64_t)ceil(seconds * (double)hz - 1e-9);
}

static void test_frame_ticks_match_baud_arithmetic(void **state)
{
    (void)state;
    /* 16 bytes at 115200 baud = 1.52778 ms -> 16 ticks of 0.1 ms; 10 bytes at 9600 = 11.458 ms */
    assert_int_equal(mns_uart_frame_ticks(115200, 10000, 16), 16);
    assert_int_equal(mns_uart_frame_ticks(9600, 10000, 10), 115);
    /* exact multiple: 1 byte at 110000 baud = 0.1 ms = exactly one tick at 10 kHz */
    assert_int_equal(mns_uart_frame_ticks(110000, 10000, 1), 1);
    const uint32_t bauds[] = {1200, 9600, 57600, 115200, 250000, 500000, 1000000};
    const uint32_t hzs[] = {1000, 10000, 20000, 100000};
    for (size_t b = 0; b < sizeof bauds / sizeof bauds[0]; b++) {
        for (size_t h = 0; h < sizeof hzs / sizeof hzs[0]; h++) {
            for (uint16_t n = 1; n <= MNS_FRAME_MAX_BYTES; n++) {
                assert_int_equal(mns_uart_frame_ticks(bauds[b], hzs[h], n), expected_ticks(bauds[b], hzs[h], n));
            }
        }
    }
}

static void test_frame_arrives_at_its_last_bit_and_queues(void **state)
{
    (void)state;
    mns_uart_t u;
    assert_int_equal(mns_uart_init(&u, 115200, 10000), MN_OK);
    uint8_t a[16], b[24], out[MNS_FRAME_MAX_BYTES];
    memset(a, 0xA5, sizeof a);
    memset(b, 0x5A, sizeof b);
    uint16_t len = 0;
    assert_int_equal(mns_uart_send(&u, 100, a, sizeof a), MN_OK);
    assert_int_equal(mns_uart_send(&u, 100, b, sizeof b), MN_OK); /* waits for the line */
    /* a: 16 bytes -> 16 ticks -> arrives at 116; b starts at 116, 24 bytes = 22.9 -> 23 ticks */
    assert_false(mns_uart_receive(&u, 115, out, sizeof out, &len));
    assert_true(mns_uart_receive(&u, 116, out, sizeof out, &len));
    assert_int_equal(len, 16);
    assert_memory_equal(out, a, 16);
    assert_false(mns_uart_receive(&u, 138, out, sizeof out, &len));
    assert_true(mns_uart_receive(&u, 139, out, sizeof out, &len));
    assert_int_equal(len, 24);
    assert_memory_equal(out, b, 24);
    assert_int_equal(u.frames_sent, 2);
    assert_int_equal(u.bytes_sent, 40);
}

static void test_never_received_in_the_sending_tick(void **state)
{
    (void)state;
    mns_uart_t u;
    /* a very fast line: the frame lasts less than one tick, still at least one tick of latency */
    assert_int_equal(mns_uart_init(&u, 2000000, 1000), MN_OK);
    uint8_t a[4] = {1, 2, 3, 4}, out[8];
    uint16_t len;
    assert_int_equal(mns_uart_send(&u, 7, a, 4), MN_OK);
    assert_false(mns_uart_receive(&u, 7, out, sizeof out, &len));
    assert_true(mns_uart_receive(&u, 8, out, sizeof out, &len));
}

static void test_bad_input_and_overflow(void **state)
{
    (void)state;
    mns_uart_t u;
    uint8_t a[MNS_FRAME_MAX_BYTES + 1] = {0};
    assert_int_equal(mns_uart_init(NULL, 9600, 1000), MN_ERR_NULL);
    assert_int_equal(mns_uart_init(&u, 0, 1000), MN_ERR_RANGE);
    assert_int_equal(mns_uart_init(&u, 9600, 1000), MN_OK);
    assert_int_equal(mns_uart_send(&u, 0, a, 0), MN_ERR_RANGE);
    assert_int_equal(mns_uart_send(&u, 0, a, MNS_FRAME_MAX_BYTES + 1), MN_ERR_RANGE);
    assert_int_equal(mns_uart_send(&u, 0, NULL, 3), MN_ERR_NULL);
    for (int i = 0; i < MNS_UART_QUEUE; i++) {
        assert_int_equal(mns_uart_send(&u, 0, a, 8), MN_OK);
    }
    assert_int_equal(mns_uart_send(&u, 0, a, 8), MN_ERR_OVERFLOW);
    assert_int_equal(u.frames_dropped, 1);
    assert_int_equal(u.count, MNS_UART_QUEUE);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_frame_ticks_match_baud_arithmetic),
        cmocka_unit_test(test_frame_arrives_at_its_last_bit_and_queues),
        cmocka_unit_test(test_never_received_in_the_sending_tick),
        cmocka_unit_test(test_bad_input_and_overflow),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
