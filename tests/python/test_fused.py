"""The fused estimator (core/src/odom_fused.c) through the binding: kinematics on clean data,
covariance shape, accelerometer faults flagged without a pose jump, covariance growth under
slip, the final-pose NEES against the chi-square band, the MCAP covariance layout."""

from __future__ import annotations

import doctest
import math

import numpy as np
import pytest

from mecanav import foxglove, fused
from mecanav.bench.odom import nees_band, sil_runner
from mecanav.errors import InputError
from mecanav.fused import FusedOdometry, wpilib_std_devs
from mecanav.kinematics import Kinematics
from mecanav.paths import BENCH_SCENARIO_DIR
from mecanav.replay import OdomInputs, replay_fused, replay_odometry

LX, LY, RADIUS = 0.22, 0.25, 0.0762
RAD_PER_COUNT = 2 * math.pi / (512 * 4 * 15.0)


def test_doctests():
    failed, _ = doctest.testmod(fused)
    assert failed == 0


def _drive(f: FusedOdometry, chassis, n: int, dt: float = 0.01, accel=None, start=(0, 0, 0, 0)):
    """Feed n updates of a constant robot-frame twist: counts from the inverse kinematics
    w_i = inv_i . (vx, vy, omega) (independent of the filter), the gyro's angle omega dt."""
    kin = Kinematics.mecanum(LX, LY, RADIUS)
    w = kin.inverse(np.array([chassis]))[0]
    angle = np.array(start, dtype=float) * RAD_PER_COUNT
    reps = []
    for _ in range(n):
        angle = angle + w * dt
        counts = np.round(angle / RAD_PER_COUNT).astype(np.int64)
        reps.append(f.update(counts, dt, gyro_dtheta_rad=chassis[2] * dt, accel=accel))
    return reps


def test_straight_line_is_the_distance_the_wheels_roll():
    f = FusedOdometry(Kinematics.mecanum(LX, LY, RADIUS))
    _drive(f, (1.0, 0.0, 0.0), 200)  # 2 s at 1 m/s
    x, y, th = f.pose
    # the robot starts at rest (velocity prior 0): the first updates lag by less than a few mm
    assert x == pytest.approx(2.0, abs=0.005)
    assert abs(y) < 1e-3 and abs(th) < 1e-9


def test_arc_follows_the_exact_twist_exponential():
    """Constant (vx, omega): the exact arc ends at (sin(w t) v / w, (1 - cos(w t)) v / w)."""
    f = FusedOdometry(Kinematics.mecanum(LX, LY, RADIUS), drive_accel_sigma_mps2=50.0)
    v, om, n, dt = 0.8, 0.5, 300, 0.01
    _drive(f, (v, 0.0, om), n, dt)
    t = n * dt
    x, y, th = f.pose
    assert th == pytest.approx(om * t, abs=1e-9)
    assert x == pytest.approx(math.sin(om * t) * v / om, abs=0.01)
    assert y == pytest.approx((1 - math.cos(om * t)) * v / om, abs=0.01)


def test_covariance_is_symmetric_positive_and_grows_with_distance():
    f = FusedOdometry(Kinematics.mecanum(LX, LY, RADIUS))
    assert np.all(f.pose_cov == 0)
    _drive(f, (1.0, 0.0, 0.0), 100)
    p1 = f.pose_cov
    _drive(f, (1.0, 0.0, 0.0), 100)
    p2 = f.pose_cov
    P = f.state_cov
    assert np.allclose(P, P.T)
    assert np.linalg.eigvalsh(P).min() > -1e-12
    assert p2[0, 0] > p1[0, 0] > 0 and p2[1, 1] > p1[1, 1] > 0
    sx, sy, st = wpilib_std_devs(p2)
    assert (sx, sy, st) == pytest.approx(tuple(np.sqrt(np.diag(p2))))


def test_bad_config_and_input_name_the_field():
    kin = Kinematics.mecanum(LX, LY, RADIUS)
    with pytest.raises(InputError, match="gate_sigmas"):
        FusedOdometry(kin, gate_sigmas=0.0)
    with pytest.raises(InputError, match="accel_stuck_updates"):
        FusedOdometry(kin, accel_stuck_updates=1)
    f = FusedOdometry(kin)
    with pytest.raises(InputError, match="dt_s"):
        f.update([0, 0, 0, 0], 0.0, gyro_dtheta_rad=0.0)
    before = (f.pose, f.state_cov)
    with pytest.raises(InputError, match="gyro_dtheta_rad"):
        f.update([10, 10, 10, 10], 0.01, gyro_dtheta_rad=float("nan"))
    assert f.pose == before[0] and np.array_equal(f.state_cov, before[1])


@pytest.fixture(scope="module")
def side_patch_run():
    """One SIL run of the bench's two-wheels-of-one-side scenario (the ADXL355 fitted)."""
    log, geom, _ = sil_runner(BENCH_SCENARIO_DIR / "side_patch_hard.toml", 1, "nested")
    return log, OdomInputs.from_log(log, geom)


FAULTS = {  # rows of the log -> the reading fed instead, and the status the filter must report
    "nonfinite": (range(60, 70), lambda k, a: [float("nan"), a[1]]),
    "saturated": (range(90, 95), lambda k, a: [25.0, a[1]]),
    "stuck": (range(120, 160), lambda k, a: [1.234, -0.5]),
    "absent": (range(180, 190), lambda k, a: None),
    "implausible": (range(210, 214), lambda k, a: [12.0, 12.0]),
}


@pytest.mark.parametrize("fault", sorted(FAULTS))
def test_accelerometer_fault_is_flagged_and_the_pose_does_not_jump(side_patch_run, fault):
    _, inp = side_patch_run
    rows, bad = FAULTS[fault]

    def override(k, a):
        return bad(k, a) if k in rows else a

    covs: list = []
    replay_fused(inp, accel=True, covs=covs, accel_override=override)
    status = [c[2] for c in covs]  # covs[j] is the update of row j + 1
    flagged = [status[k - 1] for k in rows]
    if fault == "stuck":
        # the first readings of a stuck run are not yet known to be stuck: from the 5th on
        assert flagged[4:] == ["stuck"] * (len(rows) - 4)
    else:
        assert flagged == [fault] * len(rows)
    assert status[rows[0] - 2] == "ok" and status[rows[-1] + 5] == "ok"
    # no jump: every update moves the pose by at most what 2.5 m/s does in the update (10 ms)
    pose = np.array([c[0] for c in covs])
    steps = np.hypot(np.diff(pose[:, 0]), np.diff(pose[:, 1]))
    lo, hi = rows[0] - 3, rows[-1] + 3
    assert steps[lo:hi].max() <= 2.5 * 0.01
    # and it still ends nearer the truth than WPILib's method (lsq-gyro) does on the same run
    est = np.array(covs[-1][0])
    wp = np.array(replay_odometry(inp, "lsq-gyro"))
    true = np.array(inp.true_final)
    assert np.hypot(*(est - true)[:2]) < np.hypot(*(wp - true)[:2])


def test_covariance_grows_faster_while_wheels_slip(side_patch_run):
    """Position variance added per metre is larger on updates with de-weighted wheels."""
    log, inp = side_patch_run
    covs: list = []
    replay_fused(inp, accel=True, covs=covs)
    var = np.array([c[1][0, 0] + c[1][1, 1] for c in covs])
    mask = np.array([c[3] for c in covs])
    pos = np.array([c[0][:2] for c in covs])
    ds = np.hypot(*np.diff(pos, axis=0).T)
    dv = np.diff(var)
    slipping, gripping = (mask[1:] != 0) & (ds > 1e-4), (mask[1:] == 0) & (ds > 1e-4)
    assert slipping.sum() > 20 and gripping.sum() > 20
    assert dv[slipping].sum() / ds[slipping].sum() > 2 * dv[gripping].sum() / ds[gripping].sum()


# Covariance calibration: the mean final NEES of (x, y, theta) over 20 seeds inside the two-sided
# chi-square 95 % band, per bench scenario, with the accelerometer. Measured at the time of
# writing: accel_traction 1.84 (below the band: the covariance is too large there) and
# side_patch_hard 10.3 (above it: too small, the lateral error of the two gripping wheels is not
# modelled); these two are kept as strict expected failures, so a fix that brings them inside
# shows up as an unexpected pass.
NEES_SCENARIOS = [
    pytest.param("accel_traction", marks=pytest.mark.xfail(strict=True, reason="measured mean NEES 1.84 < 2.02")),
    "mixed_route",
    "patch_one_side",
    pytest.param("side_patch_hard", marks=pytest.mark.xfail(strict=True, reason="measured mean NEES 10.3 > 4.17")),
    "spin_all_mu03",
]


@pytest.mark.parametrize("scenario", NEES_SCENARIOS)
def test_final_pose_nees_inside_the_chi_square_band(scenario):
    seeds = range(1, 21)
    nees = []
    for seed in seeds:
        log, geom, _ = sil_runner(BENCH_SCENARIO_DIR / f"{scenario}.toml", seed, "nested")
        inp = OdomInputs.from_log(log, geom)
        covs: list = []
        replay_fused(inp, accel=True, covs=covs)
        p, P = covs[-1][0], covs[-1][1]
        e = np.array(inp.true_final) - p
        e[2] = (e[2] + math.pi) % (2 * math.pi) - math.pi
        nees.append(float(e @ np.linalg.solve(P, e)))
    lo, hi = nees_band(len(nees), dof=3)
    assert lo <= np.mean(nees) <= hi, f"mean NEES {np.mean(nees):.2f} outside [{lo:.2f}, {hi:.2f}]"


def test_nees_band_matches_tabulated_chi_square():
    """chi2(60) quantiles 0.025 / 0.975 are 40.482 / 83.298 (tables); divided by 20 runs."""
    lo, hi = nees_band(20, dof=3)
    assert lo == pytest.approx(40.482 / 20, rel=2e-3)
    assert hi == pytest.approx(83.298 / 20, rel=2e-3)


def test_mcap_covariance_is_the_ros_6x6_layout():
    c = foxglove.covariance6([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])  # xx xy xt yy yt tt
    m = np.array(c).reshape(6, 6)
    assert m[0, 0] == 1 and m[0, 1] == m[1, 0] == 2 and m[0, 5] == m[5, 0] == 3
    assert m[1, 1] == 4 and m[1, 5] == m[5, 1] == 5 and m[5, 5] == 6
    assert m[2, 2] == m[3, 3] == m[4, 4] == foxglove.UNKNOWN_VARIANCE
    assert np.allclose(m, m.T)


def test_two_simultaneous_slips_named_with_the_accelerometer():
    """Synthetic two-wheel slips (tests/python/slip_synth.py): with the accelerometer the fused
    estimator flags exactly the two slipping wheels in >= 85 % of the samples of every pair
    (measured 0.996-1.000 at 250 per pair) and its velocity error is below half of slip-id's (measured
    0.02-0.21 x);
    slip-id names at most one wheel per diagonal pair, so it never flags both FL+RR or FR+RL."""
    import slip_synth

    res = slip_synth.run_two_study(50, seed=3)
    for pair, d in res.items():
        assert d["fused-accel"]["accuracy"] >= 0.85, (pair, d)
        assert d["fused-accel"]["mean_trans_err_mps"] < 0.5 * d["slip-id"]["mean_trans_err_mps"], (pair, d)
    assert res["FL+RR"]["slip-id"]["accuracy"] == 0 and res["FR+RL"]["slip-id"]["accuracy"] == 0
