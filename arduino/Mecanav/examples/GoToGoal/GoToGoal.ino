/*
 * GoToGoal - an Arduino Mega as the master of the two mecanav wheel boards: drives the robot
 * from where it stands to a goal pose and reports the pose over Serial.
 *
 * Wiring (the mecanav master board's pins, so the same sketch runs in mecanav's simulator):
 *   Serial1 (TX1 18 / RX1 19, 250000 baud) -> wheel board 0 (FL = motor 0, FR = motor 1)
 *   Serial2 (TX2 16 / RX2 17, 250000 baud) -> wheel board 1 (RL = motor 0, RR = motor 1)
 *   Serial  (USB, 115200 baud)             -> the computer: pose reports
 * Each wheel board runs the RPM loops of its two motors and answers every setpoint frame with a
 * status frame (cumulative encoder counts, measured speeds, motor duties).
 *
 * Every 10 ms: odometry from the four counts (wheels only: no gyro in this sketch), the position
 * controller's step from the estimate, one setpoint frame to each board. Every 100 ms one line
 *   pose <t_ms> <x_m> <y_m> <theta_rad> <mode>
 * (mode 0 idle, 1 running, 2 arrived), and once "arrived <t_ms> <x_m> <y_m> <theta_rad>".
 */
#include <Mecanav.h>

using namespace mecanav;

/* The robot: half wheelbase, half track, wheel radius; encoder 512 lines counted on both edges of
 * channel A (x2), 15:1 gearhead. Change these for your robot. */
static const float LX_M = 0.22f, LY_M = 0.25f, WHEEL_RADIUS_M = 0.0762f;
static const int32_t ENC_LINES = 512;
static const uint8_t ENC_DECODING = 2;
static const float GEAR_RATIO = 15.0f;

static const Pose2d GOAL = {1.0f, 0.5f, 0.5f}; /* x forward, y left (m), heading CCW (rad) */

static const uint32_t TICK_US = 10000; /* position loop: 100 Hz */
static const float DT_S = 0.01f;

static MecanumKinematics kin;
static MecanumOdometry odom;
static PositionController pc;
static ProtoLink link[2];
static mn_proto_msg_t msg;

static int32_t counts[WHEELS];
static float duty[WHEELS];
static bool answered[2];
static bool started, reported;
static uint32_t next_tick_us, ticks;

static HardwareSerial &board(uint8_t s) { return s ? Serial2 : Serial1; }

static void send_setpoint(uint8_t s, float w0, float w1, uint8_t flags)
{
    uint8_t frame[32];
    size_t n = link[s].encodeSetpoint(w0, w1, flags, frame, sizeof frame);
    if (n > 0) {
        board(s).write(frame, n);
    }
}

static void read_boards()
{
    for (uint8_t s = 0; s < 2; s++) {
        while (board(s).available() > 0) {
            if (link[s].push((uint8_t)board(s).read(), msg) && msg.type == MN_MSG_SLAVE_STATUS) {
                counts[2 * s] = msg.u.status.counts[0];
                counts[2 * s + 1] = msg.u.status.counts[1];
                duty[2 * s] = msg.u.status.command[0];
                duty[2 * s + 1] = msg.u.status.command[1];
                answered[s] = true;
            }
        }
    }
}

static void print_pose(const char *what, const Pose2d &p)
{
    Serial.print(what);
    Serial.print(' ');
    Serial.print(ticks * 10UL);
    Serial.print(' ');
    Serial.print(p.x_m, 4);
    Serial.print(' ');
    Serial.print(p.y_m, 4);
    Serial.print(' ');
    Serial.print(p.theta_rad, 4);
}

void setup()
{
    Serial.begin(115200);
    Serial1.begin(250000);
    Serial2.begin(250000);
    kin.begin(LX_M, LY_M, WHEEL_RADIUS_M);
    pc.begin(kin, PositionController::defaultConfig());
    Serial.println(F("mecanav GoToGoal"));
    next_tick_us = micros() + TICK_US;
}

void loop()
{
    read_boards();
    if ((int32_t)(micros() - next_tick_us) < 0) {
        return;
    }
    next_tick_us += TICK_US;
    ticks++;

    float w[WHEELS] = {0, 0, 0, 0};
    uint8_t flags = MN_SETPOINT_BRAKE;
    if (!started) {
        if (answered[0] && answered[1]) { /* both boards talk: start from here */
            started = odom.begin(kin, ENC_LINES, ENC_DECODING, GEAR_RATIO, ODOM_WHEELS, counts) &&
                      pc.setGoal(odom.pose(), GOAL);
        }
    } else {
        odom.setMotorCommands(duty);
        odom.update(counts, DT_S);
        const Pose2d p = odom.pose();
        if (pc.step(p, DT_S, w) && !pc.arrived()) {
            flags = MN_SETPOINT_ENABLE;
        }
        odom.setSetpoints(w);
        if (pc.arrived() && !reported) {
            reported = true;
            print_pose("arrived", p);
            Serial.println();
        }
    }
    send_setpoint(0, w[FL], w[FR], flags);
    send_setpoint(1, w[RL], w[RR], flags);
    if (ticks % 10 == 0) {
        print_pose("pose", odom.pose());
        Serial.print(' ');
        Serial.println(started ? (pc.arrived() ? 2 : 1) : 0);
    }
}
