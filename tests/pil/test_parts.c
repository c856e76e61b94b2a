/*
 * test_parts.c - unit tests of the harness's pure functions (cmocka): Timer1 duty per waveform
 * mode (ATmega32 datasheet, "16-bit Timer/Counter1", fast PWM: duty = (OCR1x + 1) / (TOP + 1)
 * non-inverting), the ADXRS450 response words (datasheet "SPI communication protocol"), the
 * ADXL355 register model read through the master's decoder (firmware/master/adxl355.c), pin names.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>

#include <cmocka.h>
#include <string.h>

#include "pil_adxl355.h"
#include "pil_adxrs450.h"
#include "../../firmware/master/adxl355.c"
#include "pil_lmd18200.h"
#include "pil_pins.h"

/* TCCR1A: COM1A1:0 bits 7:6, COM1B1:0 bits 5:4, WGM11:10 bits 1:0; TCCR1B: WGM13:12 bits 4:3, CS12:10 bits 2:0 */
static uint8_t tccr1a(unsigned com_a, unsigned com_b, unsigned wgm) { return (uint8_t)(com_a << 6 | com_b << 4 | (wgm & 3u)); }
static uint8_t tccr1b(unsigned wgm, unsigned cs) { return (uint8_t)(((wgm >> 2) & 3u) << 3 | cs); }

static void test_duty_mode14_icr_top(void **state)
{
    (void)state;
    /* 20 kHz: ICR1 = 799; OCR1A = 299 -> 300/800 */
    assert_float_equal(pil_timer1_duty(tccr1a(2, 0, 14), tccr1b(14, 1), 299, 799, 299, 0, 0), 0.375, 1e-12);
    /* inverting: 1 - 300/800 */
    assert_float_equal(pil_timer1_duty(tccr1a(3, 0, 14), tccr1b(14, 1), 299, 799, 299, 0, 0), 0.625, 1e-12);
    /* OCR = TOP: constantly high; OCR = 0: one-count spike 1/800 */
    assert_float_equal(pil_timer1_duty(tccr1a(2, 0, 14), tccr1b(14, 1), 799, 799, 0, 0, 0), 1.0, 1e-12);
    assert_float_equal(pil_timer1_duty(tccr1a(2, 0, 14), tccr1b(14, 1), 0, 799, 0, 0, 0), 1.0 / 800.0, 1e-12);
    /* channel B uses COM1B */
    assert_float_equal(pil_timer1_duty(tccr1a(0, 2, 14), tccr1b(14, 1), 399, 799, 0, 1, 0), 0.5, 1e-12);
}

static void test_duty_fixed_top_modes(void **state)
{
    (void)state;
    /* modes 5, 6, 7: TOP = 0xFF, 0x1FF, 0x3FF */
    assert_float_equal(pil_timer1_duty(tccr1a(2, 0, 5), tccr1b(5, 1), 127, 0, 0, 0, 0), 128.0 / 256.0, 1e-12);
    assert_float_equal(pil_timer1_duty(tccr1a(2, 0, 6), tccr1b(6, 1), 127, 0, 0, 0, 0), 128.0 / 512.0, 1e-12);
    assert_float_equal(pil_timer1_duty(tccr1a(2, 0, 7), tccr1b(7, 1), 127, 0, 0, 0, 0), 128.0 / 1024.0, 1e-12);
    /* mode 15: TOP = OCR1A, only OC1B makes PWM */
    assert_float_equal(pil_timer1_duty(tccr1a(0, 2, 15), tccr1b(15, 1), 99, 0, 399, 1, 0), 100.0 / 400.0, 1e-12);
}

static void test_duty_without_pwm_is_the_pin_level(void **state)
{
    (void)state;
    /* compare output disconnected: GPIO */
    assert_float_equal(pil_timer1_duty(tccr1a(0, 0, 14), tccr1b(14, 1), 299, 799, 0, 0, 1), 1.0, 0);
    assert_float_equal(pil_timer1_duty(tccr1a(0, 0, 14), tccr1b(14, 1), 299, 799, 0, 0, 0), 0.0, 0);
    /* timer stopped (CS = 0) */
    assert_float_equal(pil_timer1_duty(tccr1a(2, 0, 14), tccr1b(14, 0), 299, 799, 0, 0, 0), 0.0, 0);
    /* CTC mode 4 has no PWM */
    assert_float_equal(pil_timer1_duty(tccr1a(2, 0, 4), tccr1b(4, 1), 299, 799, 0, 0, 1), 1.0, 0);
}

static int naive_parity_odd(uint32_t x)
{
    int n = 0;
    for (int i = 0; i < 32; i++) n += (int)((x >> i) & 1u);
    return n & 1;
}

static void test_adxrs450_sensor_data(void **state)
{
    (void)state;
    const int16_t rates[] = { 0, 1, -1, 80 * 100, -80 * 300, 32767, -32768 };
    for (size_t i = 0; i < sizeof rates / sizeof rates[0]; i++) {
        uint32_t r = pil_adxrs450_respond(0x20000000u, rates[i], 0);
        assert_int_equal((r >> 26) & 3u, 1);                       /* ST = 01 valid data */
        assert_int_equal((int16_t)(uint16_t)((r >> 10) & 0xFFFFu), rates[i]);
        assert_int_equal(naive_parity_odd(r >> 16), 1);             /* P0 */
        assert_int_equal(naive_parity_odd(r), 1);                   /* P */
        assert_int_equal((r >> 1) & 0x7Fu, 0);                      /* no fault bits */
    }
}

static void test_adxrs450_startup_and_bad_command(void **state)
{
    (void)state;
    uint32_t first = pil_adxrs450_respond(0x20000003u, 1234, 1);
    assert_int_equal((first >> 26) & 3u, 0);                        /* not rate data */
    assert_true(((first >> 1) & 0x7Fu) != 0);                       /* fault bits set */
    assert_int_equal(naive_parity_odd(first), 1);
    /* 0x20000001 has even parity: the chip answers "invalid" */
    uint32_t bad = pil_adxrs450_respond(0x20000001u, 1234, 0);
    assert_int_equal((bad >> 26) & 3u, 0);
    assert_int_equal(naive_parity_odd(bad), 1);
    /* CHK bit: self-test data */
    uint32_t chk = pil_adxrs450_respond(0x20000003u, 1234, 0);
    assert_int_equal((chk >> 26) & 3u, 2);
}

static void test_pin_parse(void **state)
{
    (void)state;
    pil_pin_t p;
    assert_int_equal(pil_pin_parse("D6", &p), 0);
    assert_int_equal(p.port, 'D');
    assert_int_equal(p.bit, 6);
    assert_int_equal(pil_pin_parse("pb0", &p), 0);
    assert_int_equal(p.port, 'B');
    assert_int_equal(p.bit, 0);
    assert_int_equal(pil_pin_parse("D8", &p), -1);
    assert_int_equal(pil_pin_parse("D", &p), -1);
    assert_int_equal(pil_pin_parse(NULL, &p), -1);
}

/* One read transfer of n registers from reg, as the master clocks it. */
static void adxl_read(pil_adxl355_t *a, uint8_t reg, uint8_t *out, int n)
{
    pil_adxl355_select(a, 1);
    (void)pil_adxl355_exchange(a, adxl_cmd(reg, true));
    for (int i = 0; i < n; i++) {
        out[i] = pil_adxl355_exchange(a, 0x00);
    }
    pil_adxl355_select(a, 0);
}

static void adxl_write(pil_adxl355_t *a, uint8_t reg, uint8_t v)
{
    pil_adxl355_select(a, 1);
    (void)pil_adxl355_exchange(a, adxl_cmd(reg, false));
    (void)pil_adxl355_exchange(a, v);
    pil_adxl355_select(a, 0);
}

static void test_adxl355_identity_standby_and_samples(void **state)
{
    (void)state;
    pil_adxl355_t a;
    memset(&a, 0, sizeof a);
    pil_adxl355_reset(&a);
    uint8_t id[3], st, d[6];
    int32_t raw[2];
    adxl_read(&a, ADXL_REG_DEVID_AD, id, 3);
    assert_int_equal(adxl_check_id(id), ADXL_OK);
    /* standby after reset: no sample, DATA_RDY clear */
    pil_adxl355_set_accel(&a, 1.0, 1.0);
    adxl_read(&a, ADXL_REG_STATUS, &st, 1);
    assert_int_equal(st & ADXL_STATUS_DATA_RDY, 0);
    adxl_write(&a, ADXL_REG_POWER_CTL, 0x00);
    /* 0.5 g and -0.25 g: 128000 and -64000 LSB at 256,000 LSB/g */
    pil_adxl355_set_accel(&a, 0.5 * 9.80665, -0.25 * 9.80665);
    adxl_read(&a, ADXL_REG_STATUS, &st, 1);
    adxl_read(&a, ADXL_REG_XDATA3, d, 6);
    assert_int_equal(adxl_parse(st, d, raw), ADXL_OK);
    assert_int_equal(raw[0], 128000);
    assert_int_equal(raw[1], -64000);
    /* the data were read: DATA_RDY clear until the next sample */
    adxl_read(&a, ADXL_REG_STATUS, &st, 1);
    assert_int_equal(adxl_parse(st, d, raw), ADXL_ERR_NOT_READY);
    /* 3 g saturates the +-2 g range */
    pil_adxl355_set_accel(&a, 3.0 * 9.80665, 0.0);
    adxl_read(&a, ADXL_REG_STATUS, &st, 1);
    adxl_read(&a, ADXL_REG_XDATA3, d, 6);
    assert_int_equal(adxl_parse(st, d, raw), ADXL_ERR_SATURATED);
    /* +-4 g range: 128,000 LSB/g */
    adxl_write(&a, ADXL_REG_RANGE, 0x02);
    pil_adxl355_set_accel(&a, 3.0 * 9.80665, 0.0);
    adxl_read(&a, ADXL_REG_STATUS, &st, 1);
    adxl_read(&a, ADXL_REG_XDATA3, d, 6);
    assert_int_equal(adxl_parse(st, d, raw), ADXL_OK);
    assert_int_equal(raw[0], 384000);
}

static void test_adxl355_faults(void **state)
{
    (void)state;
    pil_adxl355_t a;
    memset(&a, 0, sizeof a);
    pil_adxl355_reset(&a);
    uint8_t id[3], st, d[6];
    int32_t raw[2];
    adxl_write(&a, ADXL_REG_POWER_CTL, 0x00);
    pil_adxl355_set_accel(&a, 1.0, 2.0);
    a.stuck = 1;
    pil_adxl355_set_accel(&a, 5.0, 5.0); /* ignored: the registers keep the old sample */
    adxl_read(&a, ADXL_REG_STATUS, &st, 1);
    adxl_read(&a, ADXL_REG_XDATA3, d, 6);
    assert_int_equal(adxl_parse(st, d, raw), ADXL_OK);
    assert_int_equal(raw[0], (int32_t)(1.0 / 9.80665 * 256000.0 + 0.5));
    a.dropped = 1;
    adxl_read(&a, ADXL_REG_DEVID_AD, id, 3);
    assert_int_equal(adxl_check_id(id), ADXL_ERR_ID);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_duty_mode14_icr_top),
        cmocka_unit_test(test_duty_fixed_top_modes),
        cmocka_unit_test(test_duty_without_pwm_is_the_pin_level),
        cmocka_unit_test(test_adxrs450_sensor_data),
        cmocka_unit_test(test_adxrs450_startup_and_bad_command),
        cmocka_unit_test(test_pin_parse),
        cmocka_unit_test(test_adxl355_identity_standby_and_samples),
        cmocka_unit_test(test_adxl355_faults),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
