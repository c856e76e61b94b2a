"""Result of one SIL run: the per-tick log as numpy arrays, the metrics, the scenario.

The log has one row per position-loop tick. Column names (``LOG_COLUMNS``) are the fixed columns
of ``log.csv`` (docs/outputs.md), in that order, followed by extra columns (``EXTRA_COLUMNS``: motor currents, duties,
the reference's progress along the route). Units: s, m, rad, rad/s, counts, rpm, m/s. ``gyro_rate`` is the rate the master's odometry used:
the chip's LSB-quantised reading minus the bias measured at start-up (``gyro_raw`` is the reading).

Metrics (:func:`compute_metrics`) are computed from the log and the scenario's route only
(distances to a polyline: :func:`distance_to_polyline_m`, the package's one implementation):

- ``final_error_m``: distance from the true final position to the last waypoint;
- ``final_heading_error_rad``: |wrapped true final heading - last waypoint heading|;
- ``rms_path_error_m`` / ``max_path_error_m``: distance of every true position to the reference
  route polyline (start, waypoints...), RMS and maximum over the log;
- ``odom_final_error_m``: distance between the estimated and the true final position;
- ``duration_s``: simulated time of the last record;
- ``arrived``: final position within ``route.tolerance_m`` and heading within
  ``route.heading_tolerance_rad`` of the last waypoint;
- ``sim_realtime_factor``: simulated seconds per wall-clock second of the run (set by the runner).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .stats import rms

WHEELS = ("fl", "fr", "rl", "rr")

LOG_COLUMNS: tuple[str, ...] = (
    "t", "x", "y", "theta", "x_est", "y_est", "theta_est", "x_ref", "y_ref", "theta_ref",
    *(f"enc_{w}" for w in WHEELS),
    "gyro_rate",
    *(f"rpm_set_{w}" for w in WHEELS),
    *(f"rpm_meas_{w}" for w in WHEELS),
    *(f"slip_true_{w}" for w in WHEELS),
    *(f"slip_flag_{w}" for w in WHEELS),
)

EXTRA_COLUMNS: tuple[str, ...] = (
    *(f"current_{w}" for w in WHEELS),  # motor current, A
    *(f"duty_{w}" for w in WHEELS),  # signed PWM duty the slave commands, -1..1
    "vx", "vy", "omega",  # true chassis twist in the field frame (m/s, m/s, rad/s)
    "arrived",  # the position controller's arrival flag (0/1)
    "gyro_raw",  # the ADXRS450 reading before the start-up bias is removed (rad/s, LSB-quantised)
    # the fused estimator (mecanav/odom_fused.h) and its inputs
    "gyro_dtheta",  # gyro angle over the update, summed at the gyro's own rate (rad)
    "accel_x", "accel_y", "accel_valid",  # mean robot-frame accelerometer reading over the update (m/s^2), 0/1
    "x_fused", "y_fused", "theta_fused",  # fused pose estimate (m, m, rad)
    "cov_xx", "cov_xy", "cov_xt", "cov_yy", "cov_yt", "cov_tt",  # its covariance (m^2, m rad, rad^2)
    "vx_fused", "vy_fused", "omega_fused",  # fused robot-frame twist (m/s, m/s, rad/s)
    "cov_vxvx", "cov_vxvy", "cov_vxw", "cov_vyvy", "cov_vyw", "cov_ww",  # its covariance
    "accel_status",  # mn_accel_status_t: 0 used, 1 absent, 2 not finite, 3 saturated, 4 stuck, 5 implausible
    "fused_deweight",  # bit k: wheel k de-weighted by the fused estimator
    *(f"trc_slip_{w}" for w in WHEELS),  # traction control: the wheel loop's MN_TRC_SLIP_* flags (core
    #                                       traction.h; a float column: NaN where the PIL cannot see them)
    "a_grip",  # traction control: the master's straight-ahead acceleration limit, m/s^2 (0 = off)
    "mu_est",  # traction control: the friction coefficient that limit implies (0 = off)
)

#: log columns of the fused pose covariance (upper triangle of x, y, theta) and of the twist's
POSE_COV_COLUMNS: tuple[str, ...] = ("cov_xx", "cov_xy", "cov_xt", "cov_yy", "cov_yt", "cov_tt")
TWIST_COV_COLUMNS: tuple[str, ...] = ("cov_vxvx", "cov_vxvy", "cov_vxw", "cov_vyvy", "cov_vyw", "cov_ww")

METRIC_KEYS: tuple[str, ...] = (
    "final_error_m", "final_heading_error_rad", "rms_path_error_m", "max_path_error_m",
    "odom_final_error_m", "duration_s", "arrived", "sim_realtime_factor",
)

_INT_COLUMNS = {*(f"enc_{w}" for w in WHEELS), *(f"slip_flag_{w}" for w in WHEELS), "arrived", "accel_valid",
                "accel_status", "fused_deweight"}


def column_dtype(name: str):
    """int64 for cumulative encoder counts, slip flags and the arrival flag, float64 otherwise."""
    return np.int64 if name in _INT_COLUMNS else np.float64


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def _dedupe_polyline(px: np.ndarray, py: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    keep = np.ones(px.size, dtype=bool)
    if px.size > 1:
        keep[1:] = np.hypot(np.diff(px), np.diff(py)) > 1e-12
    return px[keep], py[keep]


def distance_to_polyline_m(x, y, px, py, chunk: int = 2048) -> np.ndarray:
    """Shortest distance from each point (x[i], y[i]) to the polyline through (px, py) (m).

    A polyline of one point is that point. Computed exactly (projection onto each segment,
    clamped to its ends), in chunks to bound memory.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    px, py = _dedupe_polyline(np.asarray(px, dtype=float), np.asarray(py, dtype=float))
    if px.size == 0:
        raise ValueError("empty polyline")
    if px.size == 1:
        return np.hypot(x - px[0], y - py[0])
    ax, ay = px[:-1], py[:-1]
    dx, dy = np.diff(px), np.diff(py)
    len2 = dx * dx + dy * dy
    out = np.empty(x.size)
    for s in range(0, x.size, chunk):
        qx = x[s : s + chunk, None]
        qy = y[s : s + chunk, None]
        u = np.clip(((qx - ax) * dx + (qy - ay) * dy) / len2, 0.0, 1.0)
        d = np.hypot(qx - (ax + u * dx), qy - (ay + u * dy))
        out[s : s + chunk] = d.min(axis=1)
    return out


def compute_metrics(log: dict[str, np.ndarray], polyline: np.ndarray, goal: tuple[float, float, float],
                    tolerance_m: float, heading_tolerance_rad: float, sim_realtime_factor: float = float("nan")) -> dict[str, Any]:
    """Metrics of a run from its log (see the module docstring for the definitions)."""
    n = len(log["t"])
    if n == 0:
        return {k: (False if k == "arrived" else float("nan")) for k in METRIC_KEYS}
    x, y, th = log["x"], log["y"], log["theta"]
    gx, gy, gth = goal
    final_err = math.hypot(float(x[-1]) - gx, float(y[-1]) - gy)
    head_err = abs(_wrap(float(th[-1]) - gth))
    poly = np.asarray(polyline, dtype=float).reshape(-1, 2)
    d = distance_to_polyline_m(x, y, poly[:, 0], poly[:, 1])
    odom = math.hypot(float(log["x_est"][-1] - x[-1]), float(log["y_est"][-1] - y[-1]))
    return {
        "final_error_m": final_err,
        "final_heading_error_rad": head_err,
        "rms_path_error_m": rms(d),
        "max_path_error_m": float(np.max(d)),
        "odom_final_error_m": odom,
        "duration_s": float(log["t"][-1]),
        "arrived": bool(final_err <= tolerance_m and head_err <= heading_tolerance_rad),
        "sim_realtime_factor": float(sim_realtime_factor),
    }


@dataclass
class RunResult:
    """One run: ``log`` (column -> array, one row per position-loop tick), ``metrics``, ``scenario``.

    ``mode`` and ``seed`` are those the run used (the scenario's unless overridden).
    ``wall_time_s`` is the wall-clock time of the simulation itself.
    """

    log: dict[str, np.ndarray]
    metrics: dict[str, Any]
    scenario: Any
    mode: str = ""
    seed: int = 0
    wall_time_s: float = float("nan")
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def columns(self) -> list[str]:
        """Column names in log.csv order (the fixed columns first, then the extras)."""
        return [c for c in (*LOG_COLUMNS, *EXTRA_COLUMNS) if c in self.log]

    def __len__(self) -> int:
        return len(self.log["t"]) if "t" in self.log else 0

    def table(self) -> np.ndarray:
        """The log as one float64 array (rows = ticks, columns = :attr:`columns`)."""
        return np.column_stack([np.asarray(self.log[c], dtype=float) for c in self.columns])

    @classmethod
    def from_log(cls, log: dict[str, Any], scenario: Any, *, sim_realtime_factor: float = float("nan"),
                 mode: str | None = None, seed: int | None = None, wall_time_s: float = float("nan")) -> "RunResult":
        """Build a result (metrics included) from a log dict and a loaded Scenario."""
        arrays = {k: np.asarray(v, dtype=column_dtype(k)) for k, v in log.items()}
        route = scenario.data["route"]
        goal = tuple(route["waypoints"][-1])
        metrics = compute_metrics(arrays, scenario.route_polyline(), goal, route["tolerance_m"],
                                  route["heading_tolerance_rad"], sim_realtime_factor)
        return cls(arrays, metrics, scenario, mode or scenario.mode, scenario.seed if seed is None else seed, wall_time_s)
