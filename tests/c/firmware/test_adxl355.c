/* The master's ADXL355 frames and checks (firmware/master/adxl355.c, compiled in as it is):
 * the 20-bit axis decoding against the two's complement closed form for values across the range,
 * the command byte, the identity check, status and saturation checks, the scale (256,000 LSB/g). */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>
#include <math.h>

#include "../../../firmware/master/adxl355.c"

/* The datasheet's layout built independently: v as 20-bit two's complement, left justified. */
static void encode(int32_t v, uint8_t b[3])
{
    uint32_t u = (uint32_t)v & 0xFFFFFu;
    b[0] = (uint8_t)(u >> 12);
    b[1] = (uint8_t)(u >> 4);
    b[2] = (uint8_t)((u & 0xFu) << 4);
}

static void test_axis_round_trip_over_the_range(void **state)
{
    (void)state;
    for (int32_t v = -524288; v <= 524287; v += 997) {
        uint8_t b[3];
        encode(v, b);
        assert_int_equal(adxl_axis(b), v);
    }
    const int32_t edges[] = {-524288, -1, 0, 1, 524287};
    for (unsigned i = 0; i < sizeof edges / sizeof edges[0]; i++) {
        uint8_t b[3];
        encode(edges[i], b);
        assert_int_equal(adxl_axis(b), edges[i]);
    }
    /* the reserved low nibble of DATA1 is ignored */
    uint8_t b[3] = {0x00, 0x00, 0x1F};
    assert_int_equal(adxl_axis(b), 1);
}

static void test_command_and_identity(void **state)
{
    (void)state;
    assert_int_equal(adxl_cmd(ADXL_REG_XDATA3, true), 0x11);
    assert_int_equal(adxl_cmd(ADXL_REG_POWER_CTL, false), 0x5A);
    const uint8_t good[3] = {0xAD, 0x1D, 0xED}, none[3] = {0xFF, 0xFF, 0xFF}, zero[3] = {0, 0, 0};
    assert_int_equal(adxl_check_id(good), ADXL_OK);
    assert_int_equal(adxl_check_id(none), ADXL_ERR_ID);
    assert_int_equal(adxl_check_id(zero), ADXL_ERR_ID);
}

static void test_status_and_saturation(void **state)
{
    (void)state;
    uint8_t d[6];
    int32_t raw[2] = {7, 7};
    encode(256000, &d[0]); /* +1 g */
    encode(-128000, &d[3]); /* -0.5 g */
    assert_int_equal(adxl_parse(ADXL_STATUS_DATA_RDY, d, raw), ADXL_OK);
    assert_int_equal(raw[0], 256000);
    assert_int_equal(raw[1], -128000);
    assert_true(fabs((double)adxl_raw_to_mps2(raw[0]) - 9.80665) < 1e-5);
    assert_int_equal(adxl_parse(0, d, raw), ADXL_ERR_NOT_READY);
    assert_int_equal(adxl_parse(ADXL_STATUS_DATA_RDY | ADXL_STATUS_NVM_BUSY, d, raw), ADXL_ERR_BUSY);
    encode(524287, &d[3]);
    assert_int_equal(adxl_parse(ADXL_STATUS_DATA_RDY, d, raw), ADXL_ERR_SATURATED);
    encode(-524288, &d[0]);
    encode(0, &d[3]);
    assert_int_equal(adxl_parse(ADXL_STATUS_DATA_RDY, d, raw), ADXL_ERR_SATURATED);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_axis_round_trip_over_the_range),
        cmocka_unit_test(test_command_and_identity),
        cmocka_unit_test(test_status_and_saturation),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
