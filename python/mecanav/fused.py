"""The fused odometry estimator with covariance: a wrapper over ``core/src/odom_fused.c``.

An extended Kalman filter over the pose, the robot-frame velocity, the accelerometer's and the
gyro's biases and the four wheels' radius errors (``mecanav/odom_fused.h``; derivation in
``docs/derivations/fused.md``). It fuses the encoder counts, the gyro integrated at its own rate,
the motor commands and setpoints (through the slip identifier) and, when fitted, a planar
accelerometer; every update gives the pose and twist with their covariance.

Example
-------
>>> from mecanav.kinematics import Kinematics
>>> from mecanav.fused import FusedOdometry
>>> f = FusedOdometry(Kinematics.mecanum(0.22, 0.25, 0.0762))
>>> rep = f.update([307] * 4, dt_s=0.01, gyro_dtheta_rad=0.0)
>>> rep.accel_status
'absent'
>>> bool(f.pose[0] > 0 and f.pose_cov[0][0] > 0)
True
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import _native
from .errors import InputError, check_status
from .kinematics import Kinematics, _finite
from .odometry import _counts, _int_in, _opt4, _pose, _slip_config

ffi = _native.ffi
lib = _native.lib

ACCEL_STATUS = {
    lib.MN_ACCEL_OK: "ok",
    lib.MN_ACCEL_ABSENT: "absent",
    lib.MN_ACCEL_NONFINITE: "nonfinite",
    lib.MN_ACCEL_SATURATED: "saturated",
    lib.MN_ACCEL_STUCK: "stuck",
    lib.MN_ACCEL_IMPLAUSIBLE: "implausible",
}

#: tunable fields of ``mn_fused_config_t`` and the range each accepts (checked here and in C)
CONFIG_RANGES = {
    "enc_sigma_radps": "> 0", "slip_sigma_radps": "> 0", "radius_sigma": ">= 0",
    "gyro_noise_radps_rthz": ">= 0", "gyro_bias_sigma_radps": ">= 0", "gyro_bias_walk_radps_rts": ">= 0",
    "accel_noise_mps2_rthz": ">= 0", "accel_bias_sigma_mps2": ">= 0", "accel_bias_walk_mps2_rts": ">= 0",
    "accel_model_sigma_mps2": "> 0", "accel_range_mps2": "> 0", "accel_plausible_mps2": "> 0",
    "accel_stuck_updates": "an integer 2..255", "drive_accel_sigma_mps2": "> 0", "gate_sigmas": "> 0",
    "gate_floor_radps": ">= 0", "slip_hold_updates": "an integer 0..255", "path_noise_m_rtm": ">= 0",
    "slip_path_noise_m_rtm": ">= 0", "creep_gain": ">= 0",
}


def _sym3(c) -> np.ndarray:
    """3 x 3 symmetric matrix from its upper triangle xx xy xt yy yt tt."""
    a = [float(v) for v in c]
    return np.array([[a[0], a[1], a[2]], [a[1], a[3], a[4]], [a[2], a[4], a[5]]])


@dataclass(frozen=True)
class FusedReport:
    """Report of one update (``mn_fused_report_t``)."""

    twist: tuple            # (vx_mps, vy_mps, omega_radps), robot frame
    pose_cov: np.ndarray    # 3 x 3, (x, y, theta) field frame
    twist_cov: np.ndarray   # 3 x 3, (vx, vy, omega) robot frame
    deweight_mask: int      # bit k: wheel k de-weighted
    gate_mask: int          # bit k: wheel k outside the innovation gate
    slip_mask: int          # bit k: wheel k judged slipping (de-weighted, |innovation| > threshold)
    accel_status: str       # one of ACCEL_STATUS's names
    innovation_radps: tuple
    slip_wheel: int         # the identifier's named wheel (-1 none)
    frozen_mask: int


def fused_config(**overrides):
    """A cffi ``mn_fused_config_t *`` with the core defaults and ``overrides`` (names as in
    :data:`CONFIG_RANGES`, plus ``counts_per_turn``, ``decoding``, ``gear_ratio``, ``slip``)."""
    cfg = ffi.new("mn_fused_config_t *")
    check_status(lib.mn_fused_config_default(cfg), "mn_fused_config_default")
    enc = {k: overrides.pop(k) for k in ("counts_per_turn", "decoding", "gear_ratio") if k in overrides}
    if "counts_per_turn" in enc:
        cfg.odom.encoder.counts_per_turn = _int_in("counts_per_turn", enc["counts_per_turn"], 1, 2**31 - 1)
    if "decoding" in enc:
        if enc["decoding"] not in (1, 2, 4) or isinstance(enc["decoding"], bool):
            raise InputError("decoding", enc["decoding"], "1, 2 or 4 (x1/x2/x4 quadrature decoding)")
        cfg.odom.encoder.decoding = int(enc["decoding"])
    if "gear_ratio" in enc:
        g = _finite("gear_ratio", enc["gear_ratio"], "a finite number > 0")
        if not g > 0:
            raise InputError("gear_ratio", enc["gear_ratio"], "a finite number > 0")
        cfg.odom.encoder.gear_ratio = g
    _slip_config(ffi.addressof(cfg.odom.slip), overrides.pop("slip", None))
    for key, value in overrides.items():
        if key not in CONFIG_RANGES:
            raise InputError(key, value, "one of " + ", ".join(CONFIG_RANGES))
        rng = CONFIG_RANGES[key]
        if rng.startswith("an integer"):
            lo = 2 if key == "accel_stuck_updates" else 0
            setattr(cfg, key, _int_in(key, value, lo, 255))
            continue
        v = _finite(key, value)
        if (rng == "> 0" and not v > 0) or (rng == ">= 0" and not v >= 0):
            raise InputError(key, value, rng)
        setattr(cfg, key, v)
    return cfg


class FusedOdometry:
    """The fused estimator (wraps ``mn_fused_t``). ``accel`` in :meth:`update` is the mean
    robot-frame acceleration over the update with the start-up bias removed (None: none fitted
    or a dropped sample); ``gyro_dtheta_rad`` the gyro's angle over the update summed at its own
    rate (None: ``gyro_rate_radps`` x dt)."""

    def __init__(self, kinematics: Kinematics, counts=(0, 0, 0, 0), pose=(0.0, 0.0, 0.0), **config):
        if not isinstance(kinematics, Kinematics):
            raise InputError("kinematics", kinematics, "a mecanav.kinematics.Kinematics")
        self.kinematics = kinematics  # keeps the C struct alive
        self._cfg = fused_config(**config)
        self._c = ffi.new("mn_fused_t *")
        c = ffi.new("int32_t[4]", _counts("counts", counts))
        p = ffi.new("mn_pose2d_t *", _pose("pose", pose))
        check_status(lib.mn_fused_init(self._c, kinematics._c, self._cfg, c, p), "mn_fused_init",
                     dict(CONFIG_RANGES))
        self._in = ffi.new("mn_fused_input_t *")
        self._rep = ffi.new("mn_fused_report_t *")
        self._pose = ffi.new("mn_pose2d_t *")
        self._cov = ffi.new("mn_real_t[6]")

    @property
    def pose(self) -> tuple[float, float, float]:
        x = self._c.x
        return (float(x[lib.MN_FUSED_X]), float(x[lib.MN_FUSED_Y]), float(x[lib.MN_FUSED_TH]))

    @property
    def pose_cov(self) -> np.ndarray:
        """3 x 3 covariance of (x, y, theta), field frame (m^2, m rad, rad^2)."""
        check_status(lib.mn_fused_get_pose(self._c, self._pose, self._cov), "mn_fused_get_pose")
        return _sym3(self._cov)

    @property
    def state_cov(self) -> np.ndarray:
        """The whole 12 x 12 covariance (state order in ``mecanav/odom_fused.h``)."""
        return np.array([[float(v) for v in row] for row in self._c.P])

    def reset(self, counts, pose=(0.0, 0.0, 0.0)) -> None:
        c = ffi.new("int32_t[4]", _counts("counts", counts))
        p = ffi.new("mn_pose2d_t *", _pose("pose", pose))
        check_status(lib.mn_fused_reset(self._c, c, p), "mn_fused_reset")

    def update(self, counts, dt_s: float, gyro_rate_radps: float | None = None, gyro_dtheta_rad: float | None = None,
               accel=None, setpoint_radps=None, motor_cmd=None) -> FusedReport:
        dt = _finite("dt_s", dt_s, "a finite number > 0")
        if not dt > 0:
            raise InputError("dt_s", dt_s, "a finite number > 0")
        inp = self._in
        inp.odom.counts = _counts("counts", counts)
        if gyro_dtheta_rad is not None:
            th = _finite("gyro_dtheta_rad", gyro_dtheta_rad)
            inp.gyro_dtheta_rad, inp.gyro_dtheta_valid = th, True
            rate = th / dt if gyro_rate_radps is None else _finite("gyro_rate_radps", gyro_rate_radps)
            inp.odom.gyro_valid, inp.odom.gyro_rate_radps = True, rate
        elif gyro_rate_radps is not None:
            inp.gyro_dtheta_valid = False
            inp.odom.gyro_valid, inp.odom.gyro_rate_radps = True, _finite("gyro_rate_radps", gyro_rate_radps)
        else:
            inp.gyro_dtheta_valid = False
            inp.odom.gyro_valid, inp.odom.gyro_rate_radps = False, 0.0
        if accel is None:
            inp.accel_valid = False
            inp.accel_mps2 = [0.0, 0.0]
        else:
            try:
                ax, ay = (float(v) for v in accel)
            except (TypeError, ValueError):
                raise InputError("accel", accel, "(ax_mps2, ay_mps2) or None") from None
            inp.accel_valid = True  # non-finite readings are the filter's to flag, not an error
            inp.accel_mps2 = [ax, ay]
        sp = _opt4("setpoint_radps", setpoint_radps)
        inp.odom.setpoint_valid = sp is not None
        inp.odom.setpoint_radps = list(sp) if sp is not None else [0.0] * 4
        mc = _opt4("motor_cmd", motor_cmd, bound=1.0)
        inp.odom.motor_cmd_valid = mc is not None
        inp.odom.motor_cmd = list(mc) if mc is not None else [0.0] * 4
        check_status(lib.mn_fused_update(self._c, inp, dt, self._rep), "mn_fused_update",
                     {"counts, dt_s, gyro": "counts that change by a finite speed, 0 < dt_s <= 1, finite gyro"},
                     value=(counts, dt_s))
        return _report(self._rep)


def _report(r) -> FusedReport:
    return FusedReport(
        twist=(float(r.twist.vx_mps), float(r.twist.vy_mps), float(r.twist.omega_radps)),
        pose_cov=_sym3(r.pose_cov),
        twist_cov=_sym3(r.twist_cov),
        deweight_mask=int(r.deweight_mask),
        gate_mask=int(r.gate_mask),
        slip_mask=int(r.slip_mask),
        accel_status=ACCEL_STATUS.get(int(r.accel_status), str(int(r.accel_status))),
        innovation_radps=tuple(float(v) for v in r.innovation_radps),
        slip_wheel=int(r.odom.slip_wheel),
        frozen_mask=int(r.odom.frozen_mask),
    )


def wpilib_std_devs(pose_cov) -> tuple[float, float, float]:
    """WPILib pose-estimator standard deviations (x m, y m, theta rad) from a pose covariance:
    the square roots of its diagonal (docs/derivations/fused.md, "Covariance out")."""
    c = np.asarray(pose_cov, dtype=float)
    if c.shape != (3, 3) or not np.all(np.isfinite(c)):
        raise InputError("pose_cov", pose_cov, "a finite 3 x 3 covariance")
    d = np.diag(c)
    if np.any(d < 0):
        raise InputError("pose_cov", pose_cov, "a covariance with a non-negative diagonal")
    return tuple(float(math.sqrt(v)) for v in d)
