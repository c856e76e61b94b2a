"""Synthetic runs for tests and harness checks, independent of the SIL and of the core: wheel
counts from robotpy-wpimath's kinematics, a gyro with white noise, exact truth."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..replay import REFERENCE_GEOMETRY, OdomGeometry
from ..result import WHEELS
from .estimators import wpilib_kinematics


def synthetic_log(seed: int, *, duration_s: float = 4.0, rate_hz: float = 100.0, v_max_mps: float = 2.0,
                  accel_mps2: float = 3.0, slip_wheel: int | None = 0, slip_mps: float = 0.4,
                  slip_braking: bool = True, omega_amp_radps: float = 0.3,
                  gyro_noise_radps: float = 0.002, geometry: OdomGeometry = REFERENCE_GEOMETRY) -> dict:
    """A log with log.csv's columns generated from kinematics, independent of the SIL and the core.

    Chassis: accelerate along x at ``accel_mps2`` to ``v_max_mps`` while turning slowly, cruise,
    brake. Wheel surface speeds come from robotpy-wpimath's ``MecanumDriveKinematics`` (an
    independent implementation); ``slip_wheel`` spins ``slip_mps`` faster than the ground while the
    robot accelerates (and slower while it brakes when ``slip_braking``), the way a wheel at its
    traction limit does. The yaw rate is ``omega_amp_radps`` x sin(pi t / duration) (x a
    seed-drawn factor 1 +- 0.2).
    Counts are the floor of the wheel's turned angle in counts; the gyro is the true rate plus
    white noise; the accelerometer (``accel_x``, ``accel_y``) the mean over the interval of the
    robot-frame inertial acceleration (dv/dt, omega v) plus white noise (0.002 m/s^2). Truth
    integrates the chassis twist exactly (constant twist per 1 ms substep).
    """
    from wpimath.kinematics import ChassisSpeeds

    g = geometry
    rng = np.random.default_rng(seed)
    rng_acc = np.random.default_rng([seed, 355])  # the accelerometer's own stream: the rest is as before
    kin = wpilib_kinematics(g)
    sub = 10
    dt = 1.0 / (rate_hz * sub)
    n = int(round(duration_s * rate_hz)) + 1
    t_acc = v_max_mps / accel_mps2
    t_brake = duration_s - t_acc
    omega_amp = omega_amp_radps * (1 + 0.2 * rng.standard_normal())
    x = y = th = 0.0
    dist = np.zeros(4)
    rows = {k: [] for k in ["t", "x", "y", "theta", "gyro_rate"] + [f"enc_{w}" for w in WHEELS]
            + [f"rpm_set_{w}" for w in WHEELS] + [f"slip_true_{w}" for w in WHEELS]
            + ["accel_x", "accel_y", "accel_valid"]}
    cps = g.counts_per_wheel_rev / (2 * math.pi * g.radius_m)
    for k in range(n):
        tk = k / rate_hz
        # substeps over (t_{k-1}, t_k]
        acc = np.zeros(2)
        if k > 0:
            for j in range(sub):
                ts = (k - 1) / rate_hz + (j + 0.5) * dt
                v = min(accel_mps2 * ts, v_max_mps, max(0.0, accel_mps2 * (duration_s - ts)))
                om = omega_amp * math.sin(math.pi * ts / duration_s)
                dv = accel_mps2 if accel_mps2 * ts < min(v_max_mps, accel_mps2 * (duration_s - ts)) else (
                    -accel_mps2 if accel_mps2 * (duration_s - ts) < min(v_max_mps, accel_mps2 * ts) else 0.0)
                acc += np.array([dv, om * v]) / sub  # robot frame: dvx/dt - om vy, dvy/dt + om vx
                ws = kin.toWheelSpeeds(ChassisSpeeds(v, 0.0, om))
                surf = np.array([ws.frontLeft, ws.frontRight, ws.rearLeft, ws.rearRight])
                slip = np.zeros(4)
                if slip_wheel is not None:
                    if ts < t_acc:
                        slip[slip_wheel] = slip_mps
                    elif ts > t_brake and slip_braking:
                        slip[slip_wheel] = -slip_mps
                dist += (surf + slip) * dt
                # exact arc for a constant twist over dt (robot frame vx = v, vy = 0)
                dth = om * dt
                if abs(dth) > 1e-12:
                    s_, c_ = math.sin(dth) / dth, (1 - math.cos(dth)) / dth
                else:
                    s_, c_ = 1.0, 0.0
                dxr, dyr = v * dt * s_, v * dt * c_
                x += dxr * math.cos(th) - dyr * math.sin(th)
                y += dxr * math.sin(th) + dyr * math.cos(th)
                th += dth
        v_now = min(accel_mps2 * tk, v_max_mps, max(0.0, accel_mps2 * (duration_s - tk)))
        om_now = omega_amp * math.sin(math.pi * tk / duration_s)
        ws = kin.toWheelSpeeds(ChassisSpeeds(v_now, 0.0, om_now))
        # the rate the gyro reports for the interval ending at t_k: mean true rate + noise
        om_mean = (omega_amp * (math.cos(math.pi * (tk - 1 / rate_hz) / duration_s) - math.cos(math.pi * tk / duration_s))
                   * duration_s / math.pi * rate_hz) if k > 0 else 0.0
        rows["t"].append(tk)
        rows["x"].append(x)
        rows["y"].append(y)
        rows["theta"].append(th)
        rows["gyro_rate"].append(om_mean + gyro_noise_radps * rng.standard_normal())
        rows["accel_x"].append(acc[0] + 0.002 * rng_acc.standard_normal())
        rows["accel_y"].append(acc[1] + 0.002 * rng_acc.standard_normal())
        rows["accel_valid"].append(1)
        for i, w in enumerate(WHEELS):
            rows[f"enc_{w}"].append(int(math.floor(dist[i] * cps)))
            sp = (ws.frontLeft, ws.frontRight, ws.rearLeft, ws.rearRight)[i]
            rows[f"rpm_set_{w}"].append(sp / g.radius_m * 60 / (2 * math.pi))
            s_now = 0.0
            if slip_wheel == i and k > 0:
                ts = tk - 0.5 / rate_hz  # the interval ending at t_k
                s_now = slip_mps if ts < t_acc else (-slip_mps if (ts > t_brake and slip_braking) else 0.0)
            rows[f"slip_true_{w}"].append(s_now)
    return {k: np.asarray(v) for k, v in rows.items()}


def synthetic_runner(scenario: str | Path, seed: int, mode: str = "nested") -> tuple[dict, OdomGeometry, dict]:
    """Stand-in for :func:`mecanav.bench.odom.sil_runner` built on :func:`synthetic_log` (tests, harness checks).
    The scenario name picks the slipping wheel: a name containing 'noslip' has none."""
    name = Path(str(scenario)).stem
    wheel = None if "noslip" in name else (seed % 4)
    return synthetic_log(seed, slip_wheel=wheel), REFERENCE_GEOMETRY, {}

