"""Plant through the binding: gyro noise spectrum, no-slip kinematics against WPILib, the
Python handle. The C validations are in tests/c/plant/test_plant.c."""

import math

import numpy as np
import pytest

from mecanav import robot
from mecanav.errors import InputError
from mecanav.plant import Plant


def welch_psd(x, fs, nseg):
    """One-sided PSD by Welch's method (Hann window, 50 % overlap, mean removed per segment)."""
    w = np.hanning(nseg)
    step = nseg // 2
    segs = [x[i:i + nseg] for i in range(0, len(x) - nseg + 1, step)]
    acc = np.zeros(nseg // 2 + 1)
    for s in segs:
        X = np.fft.rfft((s - s.mean()) * w)
        acc += np.abs(X) ** 2
    psd = 2.0 * acc / (len(segs) * fs * np.sum(w ** 2))
    psd[0] /= 2.0
    return np.fft.rfftfreq(nseg, 1.0 / fs), psd, len(segs)


def test_gyro_noise_spectrum_matches_noise_density():
    """Robot at rest: the reading is bias + noise. Below the 77.5 Hz bandwidth the one-sided PSD
    equals the datasheet density n^2 = (0.015 deg/s/sqrt(Hz))^2 times the output filter's |H|^2
    (two real poles at 77.5 / sqrt(sqrt(2) - 1) = 120 Hz: 0.95 at 20 Hz). Band 2-20 Hz (bin 1
    is biased by the per-segment mean removal); Welch over ~124 segments x 19 bins scatters by
    ~3 % (seen 0.985-1.02 over four seeds), allowed 10 %. Well above the bandwidth the spectrum
    is attenuated."""
    pl = Plant(seed=2024)
    fs, T = 1000.0, 64.0
    n = int(fs * T)
    x = np.empty(n)
    st = pl.state
    lsb = np.empty(n, dtype=np.int64)
    for k in range(n):
        pl.step([0.0] * 4, 1.0 / fs)
        x[k] = st.gyro_rate_radps
        lsb[k] = st.gyro_rate_lsb
    f, psd, nseg = welch_psd(x, fs, 1024)
    assert nseg > 100
    n_rad = 0.015 * math.pi / 180.0
    band = (f >= 2.0) & (f <= 20.0)
    fp = 77.5 / math.sqrt(math.sqrt(2.0) - 1.0)
    h2 = (1.0 / (1.0 + (f[band] / fp) ** 2)) ** 2
    ratio = psd[band].mean() / (n_rad**2 * h2.mean())
    assert 0.9 < ratio < 1.1, ratio
    high = (f >= 300.0) & (f <= 450.0)
    assert psd[high].mean() < 0.1 * n_rad**2
    # quantisation: the reading is an integer number of 1/80 deg/s
    assert np.allclose(x, lsb / 80.0 * math.pi / 180.0, rtol=0, atol=1e-15)
    # the bias is constant-ish and drawn from the seed (sigma 0.2 deg/s): |mean| well below 1 deg/s
    assert abs(np.degrees(x.mean())) < 1.0


def test_no_slip_wheel_speeds_match_wpilib():
    """Cruising with consistent duties: wheel rim speeds r*w equal WPILib's
    MecanumDriveKinematics of the chassis twist (same wheel order and signs) to the creep bound."""
    wk = pytest.importorskip("wpimath.kinematics")
    wg = pytest.importorskip("wpimath.geometry")
    p = robot.params_from_dict({"spread": {"wheel_radius": 0.0, "motor_constants": 0.0, "friction": 0.0}})
    lx, ly, r = p.lx_m, p.ly_m, p.wheel_radius_m
    kin = wk.MecanumDriveKinematics(wg.Translation2d(lx, ly), wg.Translation2d(lx, -ly),
                                    wg.Translation2d(-lx, ly), wg.Translation2d(-lx, -ly))
    ke = 1.0 / (p.motor_kv_rpm_per_v * 2 * math.pi / 60)
    for vx, vy, w in [(0.8, 0.3, 0.0), (0.0, -0.5, 0.8)]:
        ws = kin.toWheelSpeeds(wk.ChassisSpeeds(vx, vy, w))
        rim = [ws.frontLeft, ws.frontRight, ws.rearLeft, ws.rearRight]
        duty = [v / r * p.gear_ratio * ke / 24.0 for v in rim]
        pl = Plant(params=p, seed=3)
        for _ in range(150):
            pl.step(duty, 0.01)
        st = pl.state
        got = kin.toWheelSpeeds(wk.ChassisSpeeds(st.body_vx_mps, st.body_vy_mps, st.omega_radps))
        expect = [got.frontLeft, got.frontRight, got.rearLeft, got.rearRight]
        for i in range(4):
            # |slip| < 2.6e-3 m/s along the roller axis => rim speed error < 2.6e-3 / cos 45
            assert abs(r * st.wheel_speed_radps[i] - expect[i]) < 3.7e-3


def test_plant_handle_rejects_bad_input():
    pl = Plant(seed=1)
    with pytest.raises(InputError):
        pl.step([0.0] * 4, 0.0)
    with pytest.raises(InputError):
        pl.step([1.5, 0, 0, 0], 1e-3)
    with pytest.raises(InputError):
        Plant(seed=-1)
    pl.step([0.2] * 4, 1e-3)
    assert pl.state.t_s == pytest.approx(1e-3)


def test_floor_patch_through_python():
    floor = {"default_mu": 0.7, "region": [{"x_min_m": 0.1, "y_min_m": 0.15, "x_max_m": 0.6, "y_max_m": 0.35, "mu": 0.15}]}
    p = robot.params_from_dict({"driver": {"current_limit_a": 3.0}})
    pl = Plant(params=p, floor=floor, seed=9)
    for _ in range(100):
        pl.step([1.0] * 4, 1e-3)
    st = pl.state
    assert list(st.mu) == [0.15, 0.7, 0.7, 0.7]
    assert abs(st.slip_mps[0]) > 0.05
    assert max(abs(st.slip_mps[i]) for i in (1, 2, 3)) < 0.01


from hypothesis import given, settings, strategies as st  # noqa: E402

_motor = st.tuples(st.floats(0.0, 1.0), st.integers(0, 1), st.integers(0, 1))
_phase = st.tuples(st.lists(_motor, min_size=4, max_size=4), st.floats(0.0, 30.0),
                   st.sampled_from([1e-5, 3e-5, 1e-4, 1e-3, 7e-3]), st.integers(1, 60))


@settings(max_examples=25, deadline=None)
@given(phases=st.lists(_phase, min_size=1, max_size=5), seed=st.integers(0, 2**64 - 1))
def test_any_pin_sequence_keeps_invariants(phases, seed):
    """Whatever the firmware does with the pins (any duty, DIR, BRAKE, battery, step length):
    the state stays finite, |i| never exceeds the driver limit while a switch conducts (in the
    all-off state only the body diodes carry current), the energy ledger closes
    (supply = losses + kinetic + magnetic) to 1 % of the energy that went through it, counts
    follow the motor angle to +-1 and the edge lists sum to the change of count."""
    pl = Plant(seed=seed)
    s = pl.state
    lim = s.params.driver_current_limit_a
    k4 = 4 * s.params.encoder_cpr / (2 * math.pi)
    for motors, vbat, dt, n in phases:
        duty = [m[0] for m in motors]
        dirs = [m[1] for m in motors]
        brakes = [m[2] for m in motors]
        for _ in range(n):
            c0 = [s.enc[i].count for i in range(4)]
            pl.step(duty, dt, dir=dirs, brake=brakes, battery_v=vbat)
            for i in range(4):
                off = brakes[i] and duty[i] < 0.5 or s.driver_shutdown[i]
                if not off:  # the chopper limits the bridge current; diode currents are not limited
                    assert abs(s.motor_current_a[i]) <= lim + 1e-9
                e = s.enc[i]
                assert abs(e.count - s.motor_angle_rad[i] * k4) <= 1.0
                assert c0[i] + sum(e.edge[j].step for j in range(e.edge_count)) == e.count or e.edges_dropped > 0
    vals = [s.pose.x_m, s.pose.y_m, s.pose.theta_rad, s.vx_mps, s.vy_mps, s.omega_radps, s.gyro_rate_radps]
    vals += list(s.motor_speed_radps) + list(s.motor_current_a) + list(s.slip_mps)
    assert all(math.isfinite(v) for v in vals)
    en = s.energy
    losses = en.motor_copper_j + en.driver_j + en.motor_friction_j + en.gear_loss_j + en.slip_j + en.rolling_j
    assert en.motor_copper_j >= 0.0 and en.driver_j >= 0.0
    # slip and rolling work use the start-of-substep force with the midpoint speed: a sign change
    # inside the first substep can leave a rounding-size negative total
    assert en.slip_j >= -1e-9 and en.rolling_j >= -1e-9
    through = abs(en.supply_j) + losses + en.kinetic_j + en.kinetic0_j
    assert abs(en.supply_j - (losses + en.kinetic_j - en.kinetic0_j + en.magnetic_j)) <= 0.01 * through + 1e-9


def test_plant_check_command_all_within_tolerance(capsys):
    """The printed validation table (mecanav plant-check): every check within its tolerance."""
    from mecanav import cli

    assert cli.main(["plant-check"]) == 0
    out = capsys.readouterr().out
    for name in ("max_acceleration", "free_speed", "time_constant", "energy", "patch"):
        assert name in out
    assert " NO " not in out
    assert cli.main(["plant-check", "no_such_check"]) == 2
