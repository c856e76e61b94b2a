"""The odometry estimators the benchmark compares, each fed the same logged run (OdomInputs).

Each takes :class:`mecanav.replay.OdomInputs` and returns the final (x, y, theta): mecanav's
modes through :func:`mecanav.replay.replay_odometry`, robotpy-wpimath's ``MecanumDriveOdometry``
(:func:`wpilib_odometry`), and the diagnostic :func:`oracle_triplet_odometry`.
"""

from __future__ import annotations

import math
from typing import Callable, Sequence

import numpy as np

from ..errors import InputError, check_status
from ..modes import ODOM_MODE_NAMES
from ..replay import OdomInputs, final_position_error, replay_fused, replay_odometry, wrap_int32

#: Estimators compared in the odometry benchmark, in table order.
ODOM_METHODS = ("wheels", "wpilib", "paper-triplet", "slip-id", "fused", "fused-accel")
#: the fused estimator's methods: without the accelerometer (a robot without one), with it
FUSED_METHODS = {"fused": False, "fused-accel": True}
#: Diagnostics scored on the same runs (not competitors): see oracle_triplet_odometry.
DIAGNOSTIC_METHODS = ("oracle-triplet",)
#: |contact slip| above which the plant's wheel counts as slipping (diagnostics).
SLIP_THRESHOLD_MPS = 0.05

#: mecanav's odometry in ``mode`` on a logged run (the replay, under the benchmark's name).
mecanav_odometry = replay_odometry


def _ok(status: int, fn: str) -> None:
    if status != 0:
        check_status(status, fn)


def wpilib_kinematics(g):
    """robotpy-wpimath ``MecanumDriveKinematics`` of the geometry: wheel positions FL (+lx, +ly),
    FR (+lx, -ly), RL (-lx, +ly), RR (-lx, -ly) (WPILib's order = mecanav's)."""
    from wpimath.geometry import Translation2d
    from wpimath.kinematics import MecanumDriveKinematics

    return MecanumDriveKinematics(Translation2d(g.lx_m, g.ly_m), Translation2d(g.lx_m, -g.ly_m),
                                  Translation2d(-g.lx_m, g.ly_m), Translation2d(-g.lx_m, -g.ly_m))


def gyro_heading(inp: OdomInputs) -> np.ndarray:
    """Heading from the gyro alone: theta_k = theta_0 + sum_{j<=k} rate_j * (t_j - t_{j-1}).

    The rate logged at row k is the sample the master read at tick k, used for the interval that
    ends at tick k (the same rule mecanav's odometry applies to its gyro input).
    """
    dt = np.diff(inp.t_s)
    return inp.start[2] + np.concatenate(([0.0], np.cumsum(inp.gyro_radps[1:] * dt)))


def wpilib_odometry(inp: OdomInputs) -> tuple[float, float, float]:
    """robotpy-wpimath ``MecanumDriveOdometry`` on the logged counts and gyro.

    Conventions converted explicitly: wheel positions FL (+lx, +ly), FR (+lx, -ly), RL (-lx, +ly),
    RR (-lx, -ly) (WPILib's order = mecanav's); each wheel's distance in metres = counts x
    2 pi r / counts per wheel turn; the gyro angle is a ``Rotation2d`` of the integrated gyro rate
    (:func:`gyro_heading`), counter-clockwise positive as WPILib expects.
    """
    from wpimath.geometry import Pose2d, Rotation2d
    from wpimath.kinematics import MecanumDriveOdometry, MecanumDriveWheelPositions

    g = inp.geometry
    kin = wpilib_kinematics(g)
    dist = g.counts_to_m(inp.counts)
    heading = gyro_heading(inp)

    def positions(k: int) -> MecanumDriveWheelPositions:
        p = MecanumDriveWheelPositions()
        p.frontLeft, p.frontRight, p.rearLeft, p.rearRight = (float(v) for v in dist[k])
        return p

    x0, y0, th0 = inp.start
    odo = MecanumDriveOdometry(kin, Rotation2d(th0), positions(0), Pose2d(x0, y0, Rotation2d(th0)))
    pose = odo.getPose()
    for k in range(1, len(inp.t_s)):
        pose = odo.update(Rotation2d(float(heading[k])), positions(k))
    return (pose.X(), pose.Y(), pose.rotation().radians())


def oracle_triplet_odometry(inp: OdomInputs, threshold_mps: float | None = None) -> tuple[float, float, float]:
    """Diagnostic, not a competitor: knows from the plant which wheel slips most (|contact slip| >
    threshold) and takes the translation from the core's triplet without it (``mn_kin_forward_
    triplet``; least squares ``mn_kin_forward`` when nothing slips), heading from the gyro,
    integrated by the core's exact arc (``mn_odom_integrate_twist``). The error left is what a
    perfect single-wheel identifier would leave: the bound for any wheel-naming method."""
    from .. import _native

    if inp.slip_true_mps is None:
        raise NotImplementedError("the log has no slip_true columns")
    thr = SLIP_THRESHOLD_MPS if threshold_mps is None else threshold_mps
    ffi, lib = _native.ffi, _native.lib
    g = inp.geometry
    kinematics = g.kinematics()  # keeps the C struct alive while kin points to it
    kin = kinematics._c
    rad_per_count = 2 * math.pi / g.counts_per_wheel_rev
    counts = wrap_int32(inp.counts)
    dc = np.diff(counts, axis=0)
    dc = (dc + 2**31) % 2**32 - 2**31  # wrap-safe deltas, as the core takes them
    dts = np.diff(inp.t_s)
    slip = np.abs(inp.slip_true_mps)
    pose = ffi.new("mn_pose2d_t *")
    pose.x_m, pose.y_m, pose.theta_rad = inp.start
    ws = ffi.new("mn_wheel_speeds_t *")
    cs = ffi.new("mn_chassis_speeds_t *")
    for k in range(1, len(counts)):
        dt = float(dts[k - 1])
        if dt <= 0:
            continue
        ws.w_radps = (dc[k - 1] * (rad_per_count / dt)).tolist()
        if slip[k].max() > thr:
            _ok(lib.mn_kin_forward_triplet(kin, ws, int(np.argmax(slip[k])), cs), "mn_kin_forward_triplet")
        else:
            _ok(lib.mn_kin_forward(kin, ws, cs), "mn_kin_forward")
        cs.omega_radps = float(inp.gyro_radps[k])
        _ok(lib.mn_odom_integrate_twist(pose, cs, dt), "mn_odom_integrate_twist")
    return (pose.x_m, pose.y_m, pose.theta_rad)


def fused_odometry(inp: OdomInputs, accel: bool) -> tuple[float, float, float]:
    """The fused estimator (:func:`mecanav.replay.replay_fused`) with or without the logged
    accelerometer; a log without one cannot give the accelerometer method."""
    if accel and inp.accel_mps2 is None:
        raise NotImplementedError("the log has no accelerometer readings (robot without [accel] enabled)")
    return replay_fused(inp, accel=accel)


def estimator(method: str) -> Callable[[OdomInputs], tuple[float, float, float]]:
    """The estimator of a method name: one of ODOM_METHODS, DIAGNOSTIC_METHODS or an odometry mode."""
    if method == "wpilib":
        return wpilib_odometry
    if method == "oracle-triplet":
        return oracle_triplet_odometry
    if method in FUSED_METHODS:
        return lambda inp: fused_odometry(inp, FUSED_METHODS[method])
    if method in ODOM_MODE_NAMES:
        return lambda inp: replay_odometry(inp, method)
    raise InputError("method", method, " / ".join(ODOM_METHODS + DIAGNOSTIC_METHODS))


def evaluate_run(inp: OdomInputs, methods: Sequence[str] = ODOM_METHODS) -> dict:
    """Final position error (m) of every method on one run; a method that cannot run gives its
    reason instead (``{"unavailable": "..."}``), never a number."""
    out: dict[str, object] = {}
    for m in methods:
        try:
            est = estimator(m)(inp)
        except (ImportError, AttributeError, NotImplementedError) as exc:
            out[m] = {"unavailable": f"{type(exc).__name__}: {exc}"}
            continue
        out[m] = final_position_error(est, inp.true_final)
    return out

