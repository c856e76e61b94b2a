/* Mecanav.cpp - see Mecanav.h. Each method forwards to the C core and keeps its status. */
#include "Mecanav.h"

#include <string.h>

namespace mecanav {

/* float <-> mn_real_t (float on the AVR, double on a PC build of the same files) */
template <typename A, typename B> static void copy4(A *dst, const B *src)
{
    for (uint8_t i = 0; i < WHEELS; i++) {
        dst[i] = (A)src[i];
    }
}

static mn_pose2d_t to_core(const Pose2d &p)
{
    mn_pose2d_t q = {(mn_real_t)p.x_m, (mn_real_t)p.y_m, (mn_real_t)p.theta_rad};
    return q;
}

bool MecanumKinematics::begin(float lx_m, float ly_m, float wheel_radius_m)
{
    st_ = mn_kin_init_mecanum(&kin_, lx_m, ly_m, wheel_radius_m);
    return st_ == MN_OK;
}

bool MecanumKinematics::toWheels(float vx_mps, float vy_mps, float omega_radps, float wheel_radps[WHEELS]) const
{
    mn_chassis_speeds_t c = {(mn_real_t)vx_mps, (mn_real_t)vy_mps, (mn_real_t)omega_radps};
    mn_wheel_speeds_t w;
    st_ = mn_kin_inverse(&kin_, &c, &w);
    if (st_ == MN_OK) {
        copy4(wheel_radps, w.w_radps);
    }
    return st_ == MN_OK;
}

bool MecanumKinematics::toChassis(const float wheel_radps[WHEELS], float *vx_mps, float *vy_mps,
                                  float *omega_radps) const
{
    mn_wheel_speeds_t w;
    copy4(w.w_radps, wheel_radps);
    mn_chassis_speeds_t c;
    st_ = mn_kin_forward(&kin_, &w, &c);
    if (st_ == MN_OK) {
        *vx_mps = (float)c.vx_mps;
        *vy_mps = (float)c.vy_mps;
        *omega_radps = (float)c.omega_radps;
    }
    return st_ == MN_OK;
}

bool MecanumOdometry::begin(const MecanumKinematics &kin, int32_t lines_per_turn, uint8_t decoding,
                            float gear_ratio, OdometryMode mode, const int32_t counts[WHEELS])
{
    mn_odom_config_t cfg;
    (void)mn_odom_config_default(&cfg);
    cfg.mode = (uint8_t)mode;
    cfg.encoder.counts_per_turn = lines_per_turn;
    cfg.encoder.decoding = decoding;
    cfg.encoder.gear_ratio = gear_ratio;
    memset(&in_, 0, sizeof in_);
    memset(&rep_, 0, sizeof rep_);
    rep_.slip_wheel = -1;
    const mn_pose2d_t zero = {0, 0, 0};
    st_ = mn_odom_init(&odom_, kin.core(), &cfg, counts, &zero);
    return st_ == MN_OK;
}

bool MecanumOdometry::setMode(OdometryMode mode)
{
    st_ = mn_odom_set_mode(&odom_, (mn_odom_mode_t)mode);
    return st_ == MN_OK;
}

bool MecanumOdometry::reset(const int32_t counts[WHEELS], const Pose2d &pose)
{
    const mn_pose2d_t p = to_core(pose);
    st_ = mn_odom_reset(&odom_, counts, &p);
    return st_ == MN_OK;
}

void MecanumOdometry::setSetpoints(const float setpoint_radps[WHEELS])
{
    copy4(in_.setpoint_radps, setpoint_radps);
    in_.setpoint_valid = true;
}

void MecanumOdometry::setMotorCommands(const float duty[WHEELS])
{
    copy4(in_.motor_cmd, duty);
    in_.motor_cmd_valid = true;
}

bool MecanumOdometry::update(const int32_t counts[WHEELS], float dt_s, float gyro_radps, bool gyro_valid)
{
    copy4(in_.counts, counts);
    in_.gyro_rate_radps = gyro_radps;
    in_.gyro_valid = gyro_valid;
    st_ = mn_odom_update(&odom_, &in_, dt_s, &rep_);
    return st_ == MN_OK;
}

Pose2d MecanumOdometry::pose() const
{
    mn_pose2d_t p = {0, 0, 0};
    (void)mn_odom_get_pose(&odom_, &p);
    Pose2d q = {(float)p.x_m, (float)p.y_m, (float)p.theta_rad};
    return q;
}

mn_pid_config_t WheelPid::defaultConfig(float free_speed_radps)
{
    mn_pid_config_t c;
    memset(&c, 0, sizeof c);
    c.kp = (float)MN_TUNE_WHEEL_LOOP_KP;
    c.ki = (float)MN_TUNE_WHEEL_LOOP_KI;
    c.kd = (float)MN_TUNE_WHEEL_LOOP_KD;
    c.kff = free_speed_radps > 0.0f ? (float)MN_TUNE_WHEEL_LOOP_KFF_FREE_SPEED_SHARE / free_speed_radps : 0.0f;
    c.integral_max = (float)MN_TUNE_WHEEL_LOOP_INTEGRAL_MAX;
    c.out_min = -(float)MN_TUNE_WHEEL_LOOP_OUT_MAX;
    c.out_max = (float)MN_TUNE_WHEEL_LOOP_OUT_MAX;
    c.slew_per_s = (float)MN_TUNE_WHEEL_LOOP_SLEW_PER_S;
    return c;
}

bool WheelPid::begin(const mn_pid_config_t &cfg)
{
    st_ = mn_pid_init(&pid_, &cfg);
    return st_ == MN_OK;
}

float WheelPid::step(float setpoint_radps, float measured_radps, float dt_s)
{
    mn_real_t out = 0;
    st_ = mn_pid_step(&pid_, setpoint_radps, measured_radps, dt_s, &out);
    return st_ == MN_OK ? (float)out : 0.0f;
}

bool WheelPid::reset(float output)
{
    st_ = mn_pid_reset(&pid_, output);
    return st_ == MN_OK;
}

mn_posctl_config_t PositionController::defaultConfig()
{
    mn_posctl_config_t c;
    c.vmax_mps = (float)MN_TUNE_POSITION_LOOP_V_MAX_MPS;
    c.amax_mps2 = (float)MN_TUNE_POSITION_LOOP_A_MAX_MPS2;
    c.omega_max_radps = (float)MN_TUNE_POSITION_LOOP_OMEGA_MAX_RADPS;
    c.alpha_max_radps2 = (float)MN_TUNE_POSITION_LOOP_ALPHA_MAX_RADPS2;
    c.k_pos_per_s = (float)MN_TUNE_POSITION_LOOP_K_POS_PER_S;
    c.k_cross_per_s = (float)MN_TUNE_POSITION_LOOP_K_CROSS_PER_S;
    c.k_heading_per_s = (float)MN_TUNE_POSITION_LOOP_K_HEADING_PER_S;
    c.pos_tol_m = (float)MN_TUNE_POSITION_LOOP_POS_TOL_M;
    c.heading_tol_rad = (float)MN_TUNE_POSITION_LOOP_HEADING_TOL_RAD;
    c.corner_max_rad = (float)MN_TUNE_POSITION_LOOP_CORNER_MAX_RAD;
    c.wheel_max_radps = (float)MN_TUNE_POSITION_LOOP_WHEEL_MAX_RADPS;
    return c;
}

bool PositionController::begin(const MecanumKinematics &kin, const mn_posctl_config_t &cfg)
{
    memset(&out_, 0, sizeof out_);
    st_ = mn_posctl_init(&pc_, &cfg, kin.core());
    return st_ == MN_OK;
}

bool PositionController::setGoal(const Pose2d &current, const Pose2d &goal)
{
    const mn_pose2d_t c = to_core(current), g = to_core(goal);
    out_.arrived = false;
    st_ = mn_posctl_set_goal(&pc_, &c, &g);
    return st_ == MN_OK;
}

bool PositionController::setPath(const Pose2d &current, const Pose2d *waypoints, uint8_t count)
{
    if (count == 0 || count > MN_POSCTL_MAX_WAYPOINTS) {
        st_ = MN_ERR_RANGE;
        return false;
    }
    mn_pose2d_t wp[MN_POSCTL_MAX_WAYPOINTS];
    for (uint8_t i = 0; i < count; i++) {
        wp[i] = to_core(waypoints[i]);
    }
    const mn_pose2d_t c = to_core(current);
    out_.arrived = false;
    st_ = mn_posctl_set_path(&pc_, &c, wp, count);
    return st_ == MN_OK;
}

bool PositionController::stop()
{
    st_ = mn_posctl_stop(&pc_);
    return st_ == MN_OK;
}

bool PositionController::step(const Pose2d &pose, float dt_s, float wheel_radps[WHEELS])
{
    const mn_pose2d_t p = to_core(pose);
    st_ = mn_posctl_step(&pc_, &p, dt_s, &out_);
    if (st_ != MN_OK) {
        memset(wheel_radps, 0, sizeof(float) * WHEELS);
        return false;
    }
    copy4(wheel_radps, out_.wheels.w_radps);
    return true;
}

ProtoLink::ProtoLink() : seq_(0), rejected_(0)
{
    (void)mn_proto_decoder_init(&dec_);
}

size_t ProtoLink::encode(mn_proto_msg_t &msg, uint8_t *out, size_t cap)
{
    size_t n = 0;
    msg.seq = seq_;
    if (mn_proto_encode(&msg, out, cap, &n) != MN_OK) {
        return 0;
    }
    seq_++;
    return n;
}

size_t ProtoLink::encodeSetpoint(float w0_radps, float w1_radps, uint8_t flags, uint8_t *out, size_t cap)
{
    mn_msg_slave_setpoint_t sp;
    sp.w_radps[0] = w0_radps;
    sp.w_radps[1] = w1_radps;
    sp.flags = flags;
    size_t n = 0;
    if (mn_proto_encode_setpoint(&sp, seq_, out, cap, &n) != MN_OK) {
        return 0;
    }
    seq_++;
    return n;
}

bool ProtoLink::push(uint8_t byte, mn_proto_msg_t &msg)
{
    const mn_proto_result_t r = mn_proto_decoder_push(&dec_, byte, &msg);
    if (r >= MN_PROTO_ERR_COBS) {
        rejected_++;
    }
    return r == MN_PROTO_MSG;
}

} // namespace mecanav
