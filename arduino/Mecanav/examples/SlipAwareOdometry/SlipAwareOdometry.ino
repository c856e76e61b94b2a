/*
 * SlipAwareOdometry - odometry with mecanav's slip identifier: four encoders and an ADXRS450
 * gyro on SPI. The identifier compares the rotation each three-wheel subset implies with the
 * gyro and names the slipping wheel; the translation leaves that wheel out. Printed over Serial
 * (115200 baud) ten times a second: "x_m y_m theta_rad slip_mask slip_wheel" (slip_wheel -1 = none).
 *
 * Wiring: encoders as in WheelOdometry (FL A 2 B 22, FR A 3 B 23, RL A 18 B 24, RR A 19 B 25);
 * ADXRS450: SCLK 52, MOSI 51, MISO 50, CS 53 (SPI mode 0, 1 MHz, 32-bit frames). Keep the robot
 * still for the first second: the gyro's bias is averaged then.
 */
#include <Mecanav.h>
#include <SPI.h>

using namespace mecanav;

static const float LX_M = 0.22f, LY_M = 0.25f, WHEEL_RADIUS_M = 0.0762f;
static const int32_t ENC_LINES = 512;
static const float GEAR_RATIO = 15.0f;
static const uint8_t PIN_A[WHEELS] = {2, 3, 18, 19};
static const uint8_t PIN_B[WHEELS] = {22, 23, 24, 25};
static const uint8_t PIN_GYRO_CS = 53;
static const float GYRO_LSB_PER_DPS = 80.0f; /* ADXRS450 rate data: 80 LSB per deg/s */
static const uint16_t BIAS_SAMPLES = 100;

static volatile int32_t enc[WHEELS];
static void edge(uint8_t w) { enc[w] += digitalRead(PIN_A[w]) != digitalRead(PIN_B[w]) ? 1 : -1; }
static void edge_fl() { edge(FL); }
static void edge_fr() { edge(FR); }
static void edge_rl() { edge(RL); }
static void edge_rr() { edge(RR); }

static MecanumKinematics kin;
static MecanumOdometry odom;
static uint32_t last_us;
static uint8_t n;
static uint16_t bias_n;
static float bias_sum_radps, bias_radps;

static bool odd_parity(uint32_t v)
{
    v ^= v >> 16;
    v ^= v >> 8;
    v ^= v >> 4;
    v ^= v >> 2;
    v ^= v >> 1;
    return (v & 1u) != 0;
}

/* One 32-bit transfer: sends the sensor-data command (with odd parity), returns the answer to
 * the previous one. */
static uint32_t gyro_transfer()
{
    const uint32_t cmd = 0x20000000UL;
    const uint32_t out = cmd | (odd_parity(cmd) ? 0u : 1u);
    uint32_t in = 0;
    SPI.beginTransaction(SPISettings(1000000, MSBFIRST, SPI_MODE0));
    digitalWrite(PIN_GYRO_CS, LOW);
    for (int8_t b = 3; b >= 0; b--) {
        in = (in << 8) | SPI.transfer((uint8_t)(out >> (8 * b)));
    }
    digitalWrite(PIN_GYRO_CS, HIGH);
    SPI.endTransaction();
    return in;
}

/* The rate in rad/s of a valid answer (status bits 01, whole-frame odd parity), else false. */
static bool gyro_rate(uint32_t frame, float *radps)
{
    if (!odd_parity(frame) || ((frame >> 26) & 3u) != 1u) {
        return false;
    }
    const int16_t lsb = (int16_t)(uint16_t)((frame >> 10) & 0xFFFFu);
    *radps = (float)lsb / GYRO_LSB_PER_DPS * (float)(M_PI / 180.0);
    return true;
}

static void read_counts(int32_t c[WHEELS])
{
    noInterrupts();
    for (uint8_t w = 0; w < WHEELS; w++) {
        c[w] = enc[w];
    }
    interrupts();
}

void setup()
{
    Serial.begin(115200);
    void (*isr[WHEELS])() = {edge_fl, edge_fr, edge_rl, edge_rr};
    for (uint8_t w = 0; w < WHEELS; w++) {
        pinMode(PIN_A[w], INPUT_PULLUP);
        pinMode(PIN_B[w], INPUT_PULLUP);
        attachInterrupt(digitalPinToInterrupt(PIN_A[w]), isr[w], CHANGE);
    }
    pinMode(PIN_GYRO_CS, OUTPUT);
    digitalWrite(PIN_GYRO_CS, HIGH);
    SPI.begin();
    int32_t c[WHEELS];
    read_counts(c);
    kin.begin(LX_M, LY_M, WHEEL_RADIUS_M);
    if (!odom.begin(kin, ENC_LINES, 2, GEAR_RATIO, ODOM_SLIP_ID, c)) {
        Serial.println(F("odometry configuration refused"));
    }
    last_us = micros();
}

void loop()
{
    const uint32_t now = micros();
    if (now - last_us < 10000UL) {
        return;
    }
    const float dt_s = (now - last_us) * 1e-6f;
    last_us = now;
    float rate = 0.0f;
    const bool valid = gyro_rate(gyro_transfer(), &rate);
    int32_t c[WHEELS];
    read_counts(c);
    if (bias_n < BIAS_SAMPLES) { /* standing still: average the bias, keep the pose at the origin */
        if (valid) {
            bias_sum_radps += rate;
            bias_n++;
        }
        bias_radps = bias_n ? bias_sum_radps / bias_n : 0.0f;
        const Pose2d origin = {0, 0, 0};
        odom.reset(c, origin);
        return;
    }
    odom.update(c, dt_s, rate - bias_radps, valid);
    if (++n >= 10) {
        n = 0;
        const Pose2d p = odom.pose();
        Serial.print(p.x_m, 4);
        Serial.print(' ');
        Serial.print(p.y_m, 4);
        Serial.print(' ');
        Serial.print(p.theta_rad, 4);
        Serial.print(' ');
        Serial.print(odom.slipMask());
        Serial.print(' ');
        Serial.println(odom.slipWheel());
    }
}
