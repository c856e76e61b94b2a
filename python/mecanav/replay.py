"""Replaying a logged run through the core odometry, offline: the one implementation.

A SIL run logs, every position-loop tick, the cumulative encoder counts, the gyro rate the
master used, the wheel setpoints and the motor duties (``log.csv``, see :mod:`mecanav.result`).
:func:`replay_odometry` feeds those same readings to the C core's odometry (``mn_odom_update``
through :mod:`mecanav.odometry`) in any mode, from the run's first logged pose, as the SIL's
master would have run it with that mode. The benchmarks (:mod:`mecanav.bench`) and the paper
reproduction (:mod:`mecanav.paper`) compare odometry methods on the same runs this way.

The odometry is set up from the robot's *nominal* geometry (:func:`nominal_geometry`): what the
firmware knows, without the unit-to-unit spread the plant draws per seed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from .result import WHEELS

#: Roller angles of the X pattern seen from above (FL, FR, RL, RR), as ``mn_kin_init_mecanum``.
X_PATTERN_ROLLERS_RAD = (-math.pi / 4, math.pi / 4, math.pi / 4, -math.pi / 4)


@dataclass(frozen=True)
class OdomGeometry:
    """What an estimator needs to know about the robot (nominal values, not the drawn spread).

    ``counts_per_wheel_rev`` is the number of decoded encoder counts per wheel turn
    (encoder counts per channel per motor turn x decoding factor x gear ratio); ``gear_ratio``
    is motor turns per wheel turn; ``wheel_free_speed_radps`` the nominal no-load wheel speed at
    full duty (the identifier's motor model, configured as the SIL's master configures it);
    ``roller_angles_rad`` the wheels' roller angles (FL, FR, RL, RR).
    """

    lx_m: float
    ly_m: float
    radius_m: float
    counts_per_wheel_rev: float
    gear_ratio: float = 15.0
    wheel_free_speed_radps: float = 7580.0 * 2 * math.pi / 60 / 15.0
    roller_angles_rad: tuple = X_PATTERN_ROLLERS_RAD

    def counts_to_m(self, counts) -> np.ndarray:
        return np.asarray(counts, dtype=float) * (2.0 * math.pi * self.radius_m / self.counts_per_wheel_rev)

    def kinematics(self):
        """The layout as :class:`mecanav.kinematics.Kinematics` (wheels at (+-lx, +-ly))."""
        from .kinematics import Kinematics, WheelGeometry

        sx, sy = (1, 1, -1, -1), (1, -1, 1, -1)
        return Kinematics([WheelGeometry(sx[w] * self.lx_m, sy[w] * self.ly_m, 0.0, self.roller_angles_rad[w],
                                         self.radius_m) for w in range(4)])


#: The reference robot's nominal geometry (robots/reference.toml): synthetic runs and timing.
REFERENCE_GEOMETRY = OdomGeometry(lx_m=0.22, ly_m=0.25, radius_m=0.0762, counts_per_wheel_rev=512 * 4 * 15)


def nominal_geometry(scenario) -> OdomGeometry:
    """The nominal robot of a scenario (a Scenario, a scenario dict, a name or a path) as the SIL
    hands it to its master's odometry: the robot file's values without the drawn spread."""
    from . import scenario as _scenario
    from . import sil

    p = sil.native_config(_scenario.load(scenario)).plant
    gear = float(p.gear_ratio)
    return OdomGeometry(lx_m=float(p.lx_m), ly_m=float(p.ly_m), radius_m=float(p.wheel_radius_m),
                        counts_per_wheel_rev=4.0 * int(p.encoder_cpr) * gear, gear_ratio=gear,
                        wheel_free_speed_radps=float(p.motor_no_load_speed_rpm) * 2 * math.pi / 60 / gear,
                        roller_angles_rad=tuple(float(a) for a in p.roller_angle_rad))


@dataclass
class OdomInputs:
    """One logged run as the estimators see it: one row per position-loop tick.

    ``counts`` are the cumulative decoded counts (N, 4) in wheel order FL, FR, RL, RR;
    ``gyro_radps`` the gyro rate as measured (N,); ``setpoint_radps`` / ``command`` the wheel
    setpoints (rad/s) and motor commands (duty, -1..1) when the log has them. ``start`` and
    ``true_final`` are true poses (x m, y m, theta rad).
    """

    t_s: np.ndarray
    counts: np.ndarray
    gyro_radps: np.ndarray
    geometry: OdomGeometry
    start: tuple[float, float, float]
    true_final: tuple[float, float, float]
    setpoint_radps: np.ndarray | None = None
    command: np.ndarray | None = None
    label: str = ""
    slip_true_mps: np.ndarray | None = None  # the plant's contact slip (N, 4): diagnostics only
    gyro_dtheta_rad: np.ndarray | None = None  # gyro angle over each update at the gyro's own rate (N,)
    accel_mps2: np.ndarray | None = None  # mean robot-frame accelerometer reading over each update (N, 2)
    true_poses: np.ndarray | None = None  # the plant's pose per row (N, 3): calibration tests only

    @classmethod
    def from_log(cls, log: Mapping[str, np.ndarray], geometry: OdomGeometry, label: str = "") -> "OdomInputs":
        """Build from a SIL log (the columns of log.csv)."""
        def wheels(prefix: str, scale: float = 1.0):
            if not all(f"{prefix}_{w}" in log for w in WHEELS):
                return None
            return np.stack([np.asarray(log[f"{prefix}_{w}"], dtype=float) for w in WHEELS], axis=1) * scale

        counts = np.stack([np.asarray(log[f"enc_{w}"]) for w in WHEELS], axis=1).astype(np.int64)
        x, y, th = (np.asarray(log[k], dtype=float) for k in ("x", "y", "theta"))
        return cls(
            t_s=np.asarray(log["t"], dtype=float),
            counts=counts,
            gyro_radps=np.asarray(log["gyro_rate"], dtype=float),
            geometry=geometry,
            start=(float(x[0]), float(y[0]), float(th[0])),
            true_final=(float(x[-1]), float(y[-1]), float(th[-1])),
            setpoint_radps=wheels("rpm_set", 2 * math.pi / 60),
            command=wheels("duty"),
            label=label,
            slip_true_mps=wheels("slip_true"),
            gyro_dtheta_rad=np.asarray(log["gyro_dtheta"], dtype=float) if "gyro_dtheta" in log else None,
            accel_mps2=(np.stack([np.asarray(log["accel_x"], dtype=float), np.asarray(log["accel_y"], dtype=float)], axis=1)
                        if "accel_x" in log and np.any(np.asarray(log.get("accel_valid", [0])) > 0) else None),
            true_poses=np.stack([x, y, th], axis=1),
        )


def wrap_int32(counts: np.ndarray) -> np.ndarray:
    """Cumulative counts as the firmware's int32 counters hold them (two's complement wrap)."""
    return ((np.asarray(counts, dtype=np.int64) + 2**31) % 2**32 - 2**31).astype(np.int64)


def make_odometry(geometry: OdomGeometry, mode: str, counts=(0, 0, 0, 0), pose=(0.0, 0.0, 0.0)):
    """A :class:`mecanav.odometry.Odometry` configured as the SIL configures its master's: the
    logged counts are x4-decoded, one wheel turn is ``counts_per_wheel_rev`` counts."""
    from .odometry import Odometry

    g = geometry
    return Odometry(g.kinematics(), mode=mode, counts_per_turn=int(round(g.counts_per_wheel_rev / (4 * g.gear_ratio))),
                    decoding=4, gear_ratio=g.gear_ratio, counts=[int(c) for c in counts], pose=pose,
                    slip={"wheel_free_speed_radps": g.wheel_free_speed_radps})


def replay_odometry(inp: OdomInputs, mode: str, trace: list | None = None,
                    poses: list | None = None) -> tuple[float, float, float]:
    """The core odometry in ``mode`` replayed one position-loop tick at a time on the logged
    counts, gyro, setpoints and duties; returns the final pose (x, y, theta). Ticks with no time
    step are skipped. With ``trace`` (a list), the wheel each update named slipping (-1 = none)
    is appended; with ``poses`` (a list), ``(t_s, x, y, theta)`` after each update."""
    from . import _native
    from .errors import check_status

    ffi, lib = _native.ffi, _native.lib
    counts = wrap_int32(inp.counts)
    odo = make_odometry(inp.geometry, mode, counts[0], inp.start)
    ins = ffi.new("mn_odom_input_t *")
    ins.gyro_valid = True
    ins.setpoint_valid = inp.setpoint_radps is not None
    ins.motor_cmd_valid = inp.command is not None
    setp = inp.setpoint_radps.tolist() if inp.setpoint_radps is not None else None
    cmd = np.clip(inp.command, -1.0, 1.0).tolist() if inp.command is not None else None
    cl = counts.tolist()
    gy = inp.gyro_radps.tolist()
    dts = np.diff(inp.t_s).tolist()
    update = lib.mn_odom_update
    rep = ffi.new("mn_odom_report_t *") if trace is not None else ffi.NULL
    c = odo._c
    for k in range(1, len(cl)):
        if not dts[k - 1] > 0:
            continue
        ins.counts = cl[k]
        ins.gyro_rate_radps = gy[k]
        if setp is not None:
            ins.setpoint_radps = setp[k]
        if cmd is not None:
            ins.motor_cmd = cmd[k]
        st = update(c, ins, dts[k - 1], rep)
        if st != 0:
            check_status(st, "mn_odom_update")
        if trace is not None:
            trace.append(int(rep.slip_wheel))
        if poses is not None:
            p = c.pose
            poses.append((float(inp.t_s[k]), p.x_m, p.y_m, p.theta_rad))
    return odo.pose


def make_fused(geometry: OdomGeometry, counts=(0, 0, 0, 0), pose=(0.0, 0.0, 0.0), **config):
    """A :class:`mecanav.fused.FusedOdometry` configured as the SIL configures its master's."""
    from .fused import FusedOdometry

    g = geometry
    return FusedOdometry(g.kinematics(), counts=[int(c) for c in counts], pose=pose,
                         counts_per_turn=int(round(g.counts_per_wheel_rev / (4 * g.gear_ratio))), decoding=4,
                         gear_ratio=g.gear_ratio, slip={"wheel_free_speed_radps": g.wheel_free_speed_radps}, **config)


def replay_fused(inp: OdomInputs, accel: bool = True, trace: list | None = None, covs: list | None = None,
                 accel_override=None, **config) -> tuple[float, float, float]:
    """The fused estimator replayed on the logged run; ``accel=False`` ignores the accelerometer
    (as on a robot without one). ``trace`` gets one ``(slip mask, named wheel)`` per update (the
    report's slip_mask: wheels judged slipping; the named wheel: the one of them with the largest
    innovation, -1 none); ``covs`` gets one ``(pose (3,), pose covariance (3, 3), accel status name,
    de-weighted mask)`` per update. ``accel_override(k, a)``
    may replace the reading of row k (fault-injection tests). Ticks with no time step are
    skipped. Returns the final pose."""
    from . import _native
    from .errors import check_status
    from .fused import ACCEL_STATUS, _sym3

    ffi, lib = _native.ffi, _native.lib
    counts = wrap_int32(inp.counts)
    f = make_fused(inp.geometry, counts[0], inp.start, **config)
    ins = ffi.new("mn_fused_input_t *")
    o = ins.odom
    o.gyro_valid = True
    o.setpoint_valid = inp.setpoint_radps is not None
    o.motor_cmd_valid = inp.command is not None
    setp = inp.setpoint_radps.tolist() if inp.setpoint_radps is not None else None
    cmd = np.clip(inp.command, -1.0, 1.0).tolist() if inp.command is not None else None
    use_acc = accel and inp.accel_mps2 is not None
    acc = inp.accel_mps2.tolist() if use_acc else None
    dth = inp.gyro_dtheta_rad.tolist() if inp.gyro_dtheta_rad is not None else None
    ins.gyro_dtheta_valid = dth is not None
    cl = counts.tolist()
    gy = inp.gyro_radps.tolist()
    dts = np.diff(inp.t_s).tolist()
    rep = ffi.new("mn_fused_report_t *")
    c = f._c
    cov = ffi.new("mn_real_t[6]")
    pose = ffi.new("mn_pose2d_t *")
    for k in range(1, len(cl)):
        if not dts[k - 1] > 0:
            continue
        o.counts = cl[k]
        o.gyro_rate_radps = gy[k]
        if dth is not None:
            ins.gyro_dtheta_rad = dth[k]
        if setp is not None:
            o.setpoint_radps = setp[k]
        if cmd is not None:
            o.motor_cmd = cmd[k]
        if use_acc:
            a = acc[k] if accel_override is None else accel_override(k, acc[k])
            if a is None:
                ins.accel_valid = False
            else:
                ins.accel_valid = True
                ins.accel_mps2 = a
        else:
            ins.accel_valid = False
        st = lib.mn_fused_update(c, ins, dts[k - 1], rep)
        if st != 0:
            check_status(st, "mn_fused_update")
        if trace is not None:
            m = int(rep.slip_mask)
            named = -1
            if m:
                named = max((w for w in range(4) if m >> w & 1), key=lambda w: abs(rep.innovation_radps[w]))
            trace.append((m, named))
        if covs is not None:
            lib.mn_fused_get_pose(c, pose, cov)
            covs.append((np.array([pose.x_m, pose.y_m, pose.theta_rad]), _sym3(cov),
                         ACCEL_STATUS.get(int(rep.accel_status), "?"), int(rep.deweight_mask)))
    return f.pose


def final_position_error(est: Sequence[float], true: Sequence[float]) -> float:
    """Distance between an estimated and a true position (m)."""
    return float(math.hypot(est[0] - true[0], est[1] - true[1]))


def replay_errors(inp: OdomInputs, modes: Sequence[tuple[str, str]]) -> dict:
    """``{key: final position error (m)}`` of each ``(key, odometry mode)`` replayed on ``inp``."""
    return {key: final_position_error(replay_odometry(inp, mode), inp.true_final) for key, mode in modes}
