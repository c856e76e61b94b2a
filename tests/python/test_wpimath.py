"""Agreement with robotpy-wpimath's MecanumDriveKinematics to 1e-9 on 1000 random chassis speeds.

Conventions converted explicitly: wpimath takes wheel positions as Translation2d in the robot
frame (x forward, y left), in the order front-left, front-right, rear-left, rear-right (the same
order as mecanav), and gives wheel SURFACE speeds in m/s; mecanav gives wheel angular speeds in
rad/s, so m/s = rad/s * radius. wpimath's MecanumDriveKinematics assumes the standard X roller
pattern that Kinematics.mecanum() builds."""

from __future__ import annotations

import numpy as np
import pytest

wpk = pytest.importorskip("wpimath.kinematics")
from wpimath.geometry import Translation2d  # noqa: E402

from mecanav.kinematics import Kinematics  # noqa: E402

LX, LY, RADIUS = 0.22, 0.25, 0.0762


def _wpilib():
    return wpk.MecanumDriveKinematics(
        Translation2d(LX, LY), Translation2d(LX, -LY), Translation2d(-LX, LY), Translation2d(-LX, -LY)
    )


def test_inverse_agrees_with_wpimath():
    rng = np.random.default_rng(20261214)
    kin = Kinematics.mecanum(LX, LY, RADIUS)
    ref = _wpilib()
    chassis = np.column_stack([rng.uniform(-4, 4, 1000), rng.uniform(-4, 4, 1000), rng.uniform(-6, 6, 1000)])
    ours_mps = kin.inverse(chassis) * RADIUS
    for c, ours in zip(chassis, ours_mps):
        ws = ref.toWheelSpeeds(wpk.ChassisSpeeds(*c))
        theirs = [ws.frontLeft, ws.frontRight, ws.rearLeft, ws.rearRight]
        assert np.allclose(ours, theirs, rtol=0, atol=1e-9)


def test_forward_agrees_with_wpimath():
    rng = np.random.default_rng(7)
    kin = Kinematics.mecanum(LX, LY, RADIUS)
    ref = _wpilib()
    wheels_mps = rng.uniform(-4, 4, (1000, 4))  # also inconsistent speeds: both are least squares
    ours = kin.forward(wheels_mps / RADIUS)
    for w, o in zip(wheels_mps, ours):
        c = ref.toChassisSpeeds(wpk.MecanumDriveWheelSpeeds(*w))
        assert np.allclose(o, [c.vx, c.vy, c.omega], rtol=0, atol=1e-9)
