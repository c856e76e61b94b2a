/*
 * WheelOdometry - the robot's pose from four quadrature encoders on an Arduino Mega, printed over
 * Serial (115200 baud) ten times a second as "x_m y_m theta_rad".
 *
 * Wiring: channel A of each encoder on an external-interrupt pin, channel B on any digital pin:
 *   FL: A 2,  B 22      FR: A 3,  B 23      RL: A 18, B 24      RR: A 19, B 25
 * Every edge of A counts one (x2 decoding): +1 when A differs from B, -1 when they are equal
 * (swap A and B of a wheel that counts backwards when the robot drives forward).
 */
#include <Mecanav.h>

using namespace mecanav;

static const float LX_M = 0.22f, LY_M = 0.25f, WHEEL_RADIUS_M = 0.0762f;
static const int32_t ENC_LINES = 512;
static const float GEAR_RATIO = 15.0f;

static const uint8_t PIN_A[WHEELS] = {2, 3, 18, 19};
static const uint8_t PIN_B[WHEELS] = {22, 23, 24, 25};

static volatile int32_t enc[WHEELS];

static void edge(uint8_t w)
{
    enc[w] += digitalRead(PIN_A[w]) != digitalRead(PIN_B[w]) ? 1 : -1;
}
static void edge_fl() { edge(FL); }
static void edge_fr() { edge(FR); }
static void edge_rl() { edge(RL); }
static void edge_rr() { edge(RR); }

static MecanumKinematics kin;
static MecanumOdometry odom;
static uint32_t last_us;
static uint8_t n;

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
    int32_t c[WHEELS];
    read_counts(c);
    kin.begin(LX_M, LY_M, WHEEL_RADIUS_M);
    if (!odom.begin(kin, ENC_LINES, 2, GEAR_RATIO, ODOM_WHEELS, c)) {
        Serial.println(F("odometry configuration refused"));
    }
    last_us = micros();
}

void loop()
{
    const uint32_t now = micros();
    if (now - last_us < 10000UL) { /* 100 Hz */
        return;
    }
    const float dt_s = (now - last_us) * 1e-6f;
    last_us = now;
    int32_t c[WHEELS];
    read_counts(c);
    odom.update(c, dt_s);
    if (++n >= 10) {
        n = 0;
        const Pose2d p = odom.pose();
        Serial.print(p.x_m, 4);
        Serial.print(' ');
        Serial.print(p.y_m, 4);
        Serial.print(' ');
        Serial.println(p.theta_rad, 4);
    }
}
