"""Odometry through the binding: agreement with robotpy-wpimath's MecanumDriveOdometry (least
squares + gyro heading, twist exponential) on logged counts, exact arc, modes, bad input."""

from __future__ import annotations

import doctest
import math

import numpy as np
import pytest

from mecanav import calibration, kinematics, odometry
from mecanav.errors import InputError
from mecanav.kinematics import Kinematics
from mecanav.odometry import Odometry, SlipIdentifier, integrate_twist

LX, LY, RADIUS = 0.22, 0.25, 0.0762
CPT, DEC, GEAR = 512, 4, 15.0
RAD_PER_COUNT = 2 * math.pi / (CPT * DEC * GEAR)


def test_doctests():
    for mod in (kinematics, odometry, calibration):
        failed, _ = doctest.testmod(mod)
        assert failed == 0, mod.__name__


def _random_log(rng, n=600, dt=0.01):
    """Consistent wheel motion (no slip) with changing speeds: cumulative counts and true gyro."""
    kin = Kinematics.mecanum(LX, LY, RADIUS)
    t = np.arange(n) * dt
    chassis = np.column_stack([1.2 * np.sin(0.7 * t) + 0.3, 0.8 * np.cos(0.4 * t), 1.5 * np.sin(0.9 * t)])
    w = kin.inverse(chassis)
    angle = np.cumsum(w * dt, axis=0)
    counts = np.round(angle / RAD_PER_COUNT).astype(np.int64)
    return kin, counts, chassis[:, 2], dt


def test_lsq_gyro_agrees_with_wpimath_odometry():
    wpk = pytest.importorskip("wpimath.kinematics")
    from wpimath.geometry import Pose2d, Rotation2d, Translation2d

    kin, counts, gyro, dt = _random_log(np.random.default_rng(1))
    odo = Odometry(kin, mode="lsq-gyro", counts_per_turn=CPT, decoding=DEC, gear_ratio=GEAR, counts=[0] * 4)
    ref_k = wpk.MecanumDriveKinematics(Translation2d(LX, LY), Translation2d(LX, -LY), Translation2d(-LX, LY),
                                       Translation2d(-LX, -LY))

    def positions(c):  # wpimath wants wheel distances in m: counts -> rad -> m
        d = [float(x) * RAD_PER_COUNT * RADIUS for x in c]
        p = wpk.MecanumDriveWheelPositions()
        p.frontLeft, p.frontRight, p.rearLeft, p.rearRight = d
        return p

    heading = 0.0
    ref = wpk.MecanumDriveOdometry(ref_k, Rotation2d(heading), positions([0] * 4), Pose2d())
    for k in range(len(counts)):
        odo.update(counts[k], dt, gyro_rate_radps=gyro[k])
        heading += gyro[k] * dt  # wpimath takes the gyro ANGLE: integrate the same rate
        p = ref.update(Rotation2d(heading), positions(counts[k]))
    x, y, th = odo.pose
    assert x == pytest.approx(p.X(), abs=1e-9)
    assert y == pytest.approx(p.Y(), abs=1e-9)
    assert math.remainder(th - p.rotation().radians(), 2 * math.pi) == pytest.approx(0, abs=1e-9)


def test_all_modes_agree_without_slip():
    kin, counts, gyro, dt = _random_log(np.random.default_rng(2))
    final = {}
    for mode in odometry.MODES:
        odo = Odometry(kin, mode=mode)
        poses, reports = odo.run(counts, dt, gyro_rate_radps=gyro)
        assert all(r.slip_wheel == -1 for r in reports)
        final[mode] = poses[-1]
    # wheels-only heading uses quantised counts, the others the exact gyro: agree to quantisation
    for mode, p in final.items():
        assert np.allclose(p[:2], final["lsq-gyro"][:2], atol=2e-3), mode


def test_integrate_twist_closed_form():
    vx, vy, om, t = 0.8, -0.3, 1.4, 2.0
    x, y, th = integrate_twist((0, 0, 0), (vx, vy, om), t)
    assert x == pytest.approx((vx * math.sin(om * t) - vy * (1 - math.cos(om * t))) / om, abs=1e-12)
    assert y == pytest.approx((vx * (1 - math.cos(om * t)) + vy * math.sin(om * t)) / om, abs=1e-12)
    assert th == pytest.approx(om * t, abs=1e-12)


def test_wrap_and_reset_from_python():
    kin = Kinematics.mecanum(LX, LY, RADIUS)
    odo = Odometry(kin, mode="wheels", counts=[2**31 - 10] * 4)
    rep = odo.update([2**31 + 20] * 4, 0.01)  # wraps in the int32 counter
    assert rep.wheel_radps == pytest.approx((30 * RAD_PER_COUNT / 0.01,) * 4)
    odo.reset([5, 6, 7, 8], pose=(1.0, 2.0, 0.5))
    assert odo.pose == (1.0, 2.0, 0.5)
    odo.update([5, 6, 7, 8], 0.01)
    assert odo.pose == pytest.approx((1.0, 2.0, 0.5))


def test_mode_switch_and_fallback():
    kin = Kinematics.mecanum(LX, LY, RADIUS)
    odo = Odometry(kin, mode="paper-triplet")
    assert odo.mode == "paper-triplet"
    odo.mode = "slip-id"
    assert odo.mode == "slip-id"
    rep = odo.update([10, 10, 10, 10], 0.01, gyro_rate_radps=None)
    assert rep.mode_used == "wheels" and not rep.gyro_used


def test_bad_input_names_argument():
    kin = Kinematics.mecanum(LX, LY, RADIUS)
    with pytest.raises(InputError) as e:
        Odometry(kin, mode="magic")
    assert e.value.name == "mode"
    with pytest.raises(InputError) as e:
        Odometry(kin, decoding=3)
    assert e.value.name == "decoding" and "1, 2 or 4" in e.value.allowed
    with pytest.raises(InputError) as e:
        Odometry(kin, gear_ratio=0)
    assert e.value.name == "gear_ratio"
    with pytest.raises(InputError) as e:
        Odometry(kin, slip={"residual_threshold_radps": -1})
    assert e.value.name == "slip.residual_threshold_radps"
    odo = Odometry(kin)
    before = odo.pose
    for kwargs, name in (({"dt_s": 0}, "dt_s"), ({"dt_s": float("nan")}, "dt_s"),
                         ({"dt_s": 0.01, "gyro_rate_radps": float("inf")}, "gyro_rate_radps"),
                         ({"dt_s": 0.01, "motor_cmd": [0, 0, 1.5, 0]}, "motor_cmd"),
                         ({"dt_s": 0.01, "setpoint_radps": [0, 0, 0]}, "setpoint_radps")):
        with pytest.raises(InputError) as e:
            odo.update([100, 100, 100, 100], **kwargs)
        assert e.value.name == name
    assert odo.pose == before
    with pytest.raises(InputError) as e:
        odo.update([1, 2, 3], 0.01)
    assert e.value.name == "counts"
    sid = SlipIdentifier(kin)
    with pytest.raises(InputError) as e:
        sid.update([0, 0, 0, float("nan")])
    assert e.value.name == "wheel_radps"


def test_calibration_wrapper_recovers_r():
    kin = Kinematics.mecanum(LX, LY, RADIUS)
    l_true = 1.03 * (LX + LY)
    cal = calibration.RCalibration(r0_m=(LX + LY) / math.sqrt(2))
    for om in np.linspace(-3, 3, 61):
        a = l_true * om / RADIUS  # pure spin: wheels at +-(lx+ly) omega / r
        cal.add_wheels(kin, [-a, a, -a, a], om)
    res = cal.result()
    assert res.r_m == pytest.approx(l_true / math.sqrt(2), rel=1e-12)
    assert res.rms_residual_mps == pytest.approx(0, abs=1e-12)
    assert res.count == 61
    with pytest.raises(InputError) as e:
        calibration.RCalibration(0)
    assert e.value.name == "r0_m"
    with pytest.raises(InputError) as e:
        calibration.RCalibration(0.3).result()
    assert e.value.name == "samples"
