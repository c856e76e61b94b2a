/*
 * Mecanav.h - Arduino classes over mecanav's portable C core (the same C files the firmware, the
 * simulator and the Python package build; this library only adds thin C++ wrappers).
 *
 *   MecanumKinematics   wheel speeds <-> chassis speeds (mn_kin_*)
 *   MecanumOdometry     pose from cumulative encoder counts, optional gyro; slip identifier (mn_odom_*)
 *   WheelPid            the wheel-speed PID of the RPM loop (mn_pid_*)
 *   PositionController  path following to a goal or waypoints (mn_posctl_*)
 *   ProtoLink           the master <-> slave / host wire protocol of the mecanav boards (mn_proto_*)
 *
 * Units are in the names: metres, radians, seconds; wheel order FL, FR, RL, RR; robot frame x
 * forward, y left, angles counter-clockwise. Nothing here allocates memory. Functions returning
 * bool return false when the core refuses the arguments; status() gives the core's code.
 */
#ifndef MECANAV_ARDUINO_H
#define MECANAV_ARDUINO_H

#include <stddef.h>
#include <stdint.h>

extern "C" {
#include "mecanav/kinematics.h"
#include "mecanav/odometry.h"
#include "mecanav/pid.h"
#include "mecanav/posctl.h"
#include "mecanav/protocol.h"
#include "mecanav/tuning.h"
}

namespace mecanav {

enum Wheel { FL = MN_WHEEL_FL, FR = MN_WHEEL_FR, RL = MN_WHEEL_RL, RR = MN_WHEEL_RR };
enum { WHEELS = MN_WHEEL_COUNT };

enum OdometryMode {
    ODOM_WHEELS = MN_ODOM_WHEELS,               /* heading from the wheels */
    ODOM_LSQ_GYRO = MN_ODOM_LSQ_GYRO,           /* heading from the gyro */
    ODOM_PAPER_TRIPLET = MN_ODOM_PAPER_TRIPLET, /* the three-wheel rule with a gyro */
    ODOM_SLIP_ID = MN_ODOM_SLIP_ID              /* slip identifier: names the slipping wheel */
};

struct Pose2d {
    float x_m;
    float y_m;
    float theta_rad;
};

class MecanumKinematics {
public:
    /* lx_m: half wheelbase (front-back), ly_m: half track (left-right), wheel radius. */
    bool begin(float lx_m, float ly_m, float wheel_radius_m);
    /* robot-frame speeds -> four wheel speeds (rad/s) */
    bool toWheels(float vx_mps, float vy_mps, float omega_radps, float wheel_radps[WHEELS]) const;
    /* four wheel speeds -> least-squares robot-frame speeds */
    bool toChassis(const float wheel_radps[WHEELS], float *vx_mps, float *vy_mps, float *omega_radps) const;
    const mn_kinematics_t *core() const { return &kin_; }
    mn_status_t status() const { return st_; }

private:
    mn_kinematics_t kin_;
    mutable mn_status_t st_ = MN_OK;
};

class MecanumOdometry {
public:
    /* Encoder: lines per motor turn, edges counted per line (1, 2, 4), motor turns per wheel
     * turn. Starts at pose (0, 0, 0) from the given counts. */
    bool begin(const MecanumKinematics &kin, int32_t lines_per_turn, uint8_t decoding, float gear_ratio,
               OdometryMode mode, const int32_t counts[WHEELS]);
    bool setMode(OdometryMode mode);
    bool reset(const int32_t counts[WHEELS], const Pose2d &pose);
    /* Optional slip evidence for the next update: the RPM loops' setpoints and motor duties. */
    void setSetpoints(const float setpoint_radps[WHEELS]);
    void setMotorCommands(const float duty[WHEELS]);
    /* One update from cumulative counts after dt_s; the gyro rate (rad/s, CCW +) if valid. */
    bool update(const int32_t counts[WHEELS], float dt_s, float gyro_radps = 0.0f, bool gyro_valid = false);
    Pose2d pose() const;
    float wheelRadps(uint8_t wheel) const { return rep_.wheel_radps[wheel]; }
    uint8_t slipMask() const { return rep_.slip_mask; }      /* bit k: wheel k judged slipping */
    int8_t slipWheel() const { return rep_.slip_wheel; }     /* wheel named slipping, -1 none */
    const mn_odom_report_t &report() const { return rep_; }
    const mn_odometry_t *core() const { return &odom_; }
    mn_status_t status() const { return st_; }

private:
    mn_odometry_t odom_;
    mn_odom_input_t in_;
    mn_odom_report_t rep_;
    mn_status_t st_ = MN_OK;
};

class WheelPid {
public:
    /* The gains of robots/controller.toml (tuning.h) with feedforward = 1 / free speed. */
    static mn_pid_config_t defaultConfig(float free_speed_radps);
    bool begin(const mn_pid_config_t &cfg);
    /* output (duty -1..1 with the default config) for this setpoint and measurement after dt_s */
    float step(float setpoint_radps, float measured_radps, float dt_s);
    bool reset(float output = 0.0f);
    mn_status_t status() const { return st_; }

private:
    mn_pid_t pid_;
    mn_status_t st_ = MN_OK;
};

class PositionController {
public:
    /* The limits and gains of robots/controller.toml (tuning.h). */
    static mn_posctl_config_t defaultConfig();
    bool begin(const MecanumKinematics &kin, const mn_posctl_config_t &cfg);
    bool setGoal(const Pose2d &current, const Pose2d &goal);
    bool setPath(const Pose2d &current, const Pose2d *waypoints, uint8_t count);
    bool stop();
    /* One step from the estimated pose: wheel speed setpoints (rad/s) into wheel_radps. */
    bool step(const Pose2d &pose, float dt_s, float wheel_radps[WHEELS]);
    bool arrived() const { return out_.arrived; }
    bool running() const { return pc_.mode == MN_POSCTL_RUNNING; }
    const mn_posctl_output_t &output() const { return out_; }
    mn_status_t status() const { return st_; }

private:
    mn_posctl_t pc_;
    mn_posctl_output_t out_;
    mn_status_t st_ = MN_OK;
};

/* One serial link of the mecanav protocol (COBS frames with CRC): a decoder fed byte by byte
 * and the sender's sequence counter. */
class ProtoLink {
public:
    ProtoLink();
    /* Encode msg (its seq is set here) into out; returns the bytes to send, 0 on error. */
    size_t encode(mn_proto_msg_t &msg, uint8_t *out, size_t cap);
    /* A slave setpoint frame (two wheel speeds in rad/s, MN_SETPOINT_* flags). */
    size_t encodeSetpoint(float w0_radps, float w1_radps, uint8_t flags, uint8_t *out, size_t cap);
    /* Feed one received byte; true when msg holds a valid message. */
    bool push(uint8_t byte, mn_proto_msg_t &msg);
    uint32_t rejected() const { return rejected_; }

private:
    mn_proto_decoder_t dec_;
    uint8_t seq_;
    uint32_t rejected_;
};

} // namespace mecanav

#endif
