"""A small stand-in for :class:`mecanav.result.RunResult`, built from closed-form trajectories, so the
output writers and the paper's statistics can be tested independently of the SIL; and the
distance to a straight route computed by hand, for checking the reported path errors."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

WHEELS = ("fl", "fr", "rl", "rr")


def route_distance(x, y, length):
    """Distance to the straight route (0,0)-(length,0), by hand: |y| beside it, else to the end."""
    d = np.abs(y).astype(float)
    before, after = x < 0, x > length
    d[before] = np.hypot(x[before], y[before])
    d[after] = np.hypot(x[after] - length, y[after])
    return d


@dataclass
class FakeResult:
    log: dict
    metrics: dict
    scenario: dict = field(default_factory=dict)


def straight_run(length_m=1.0, speed_mps=0.5, rate_hz=100.0, drift_mps=0.0, wobble_m=0.0,
                 wobble_hz=1.0, odom_bias=0.0, seed=0, mode="nested"):
    """A straight run along x: y drifts at ``drift_mps`` and wobbles with amplitude ``wobble_m``.

    The estimate lags the truth by the fraction ``odom_bias`` of the distance travelled along x.
    Encoder counts grow with the distance (2048 counts/motor turn, 15:1, r 0.0762 m).
    """
    rng = np.random.default_rng(seed)
    duration = length_m / speed_mps
    t = np.arange(0.0, duration + 1e-9, 1.0 / rate_hz)
    n = t.size
    x_ref = speed_mps * t
    y_ref = np.zeros(n)
    x = x_ref.copy()
    y = drift_mps * t + wobble_m * np.sin(2 * np.pi * wobble_hz * t)
    theta = 0.001 * np.sin(t)
    log = {
        "t": t, "x": x, "y": y, "theta": theta,
        "x_est": x * (1 - odom_bias), "y_est": y.copy(), "theta_est": theta + 1e-4,
        "x_ref": x_ref, "y_ref": y_ref, "theta_ref": np.zeros(n),
        "gyro_rate": np.gradient(theta, t) + 1e-3 * rng.standard_normal(n),
    }
    counts_per_m = 2048 * 15 / (2 * np.pi * 0.0762)
    rpm = speed_mps / 0.0762 * 60 / (2 * np.pi)
    for k, w in enumerate(WHEELS):
        log[f"enc_{w}"] = np.floor(counts_per_m * x).astype(np.int64) + k
        log[f"rpm_set_{w}"] = np.full(n, rpm)
        log[f"rpm_meas_{w}"] = rpm + rng.standard_normal(n)
        log[f"slip_true_{w}"] = np.abs(0.01 * rng.standard_normal(n)) * (k == 1)
        log[f"slip_flag_{w}"] = (log[f"slip_true_{w}"] > 0.015).astype(np.int64)
    end_err = float(np.hypot(x[-1] - x_ref[-1], y[-1] - y_ref[-1]))
    path = np.abs(y)
    metrics = {
        "final_error_m": end_err,
        "final_heading_error_rad": float(abs(theta[-1])),
        "rms_path_error_m": float(np.sqrt(np.mean(path ** 2))),
        "max_path_error_m": float(path.max()),
        "odom_final_error_m": float(np.hypot(x[-1] - log["x_est"][-1], y[-1] - log["y_est"][-1])),
        "duration_s": float(t[-1]),
        "arrived": True,
        "sim_realtime_factor": 500.0,
    }
    return FakeResult(log=log, metrics=metrics, scenario={"mode": mode, "seed": seed})


def fake_runner(scenario, mode, seed):
    """Stand-in for the SIL in the paper tests: the error size depends on the mode and the seed."""
    length = scenario["route"]["goal"][0]
    speed = scenario["speeds"]["v_max_mps"]
    rate = scenario["controller"]["position_hz"]
    drift = {"open": 0.02, "single": 0.0, "nested": 0.002, "nested-slip-paper": 0.0015,
             "nested-slip": 0.001}[mode] * (1 + 0.3 * seed)
    wobble = 0.01 * (1 + 0.1 * seed) if mode == "single" else 0.001
    odom_bias = {"nested": 0.01, "nested-slip-paper": 0.008, "nested-slip": 0.004}.get(mode, 0.0)
    r = straight_run(length_m=length, speed_mps=speed, rate_hz=rate, drift_mps=drift, wobble_m=wobble,
                     wobble_hz=2.0, odom_bias=odom_bias * (1 + 0.05 * seed), seed=seed, mode=mode)
    return r
