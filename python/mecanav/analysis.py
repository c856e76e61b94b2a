"""Quantities computed from a run's log: errors, distance travelled, the log's column order.

Everything here is plain numpy on the log columns of :class:`mecanav.result.RunResult` (``t``,
``x``, ``y``, ``x_est``, ``x_ref``, ...). Nothing draws; :mod:`mecanav.plots` draws what these
functions return. Statistics over seeds are in :mod:`mecanav.stats` (re-exported here).
"""

from __future__ import annotations

import math

import numpy as np

from .result import LOG_COLUMNS, WHEELS, distance_to_polyline_m
from .stats import (BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED, improvement_ci95, improvement_pct,
                    improvement_summary, mean_std, rms)

INTEGER_PREFIXES = ("enc_", "slip_flag_")


def is_integer_column(name: str) -> bool:
    """True for the columns stored as integers (cumulative encoder counts, slip flags)."""
    return name.startswith(INTEGER_PREFIXES)


def column_order(log: dict) -> list[str]:
    """The log's fixed columns first (``result.LOG_COLUMNS``), in their order, then any extra
    columns the SIL logged (sorted)."""
    missing = [c for c in LOG_COLUMNS if c not in log]
    if missing:
        raise KeyError(f"log lacks columns {missing}")
    extra = sorted(k for k in log if k not in LOG_COLUMNS)
    return list(LOG_COLUMNS) + extra


def tracking_error_m(log: dict) -> np.ndarray:
    """Distance from the true position to the reference position at each tick (m)."""
    return np.hypot(np.asarray(log["x"]) - log["x_ref"], np.asarray(log["y"]) - log["y_ref"])


def odometry_error_m(log: dict) -> np.ndarray:
    """Distance from the true position to the estimated (odometry) position at each tick (m)."""
    return np.hypot(np.asarray(log["x"]) - log["x_est"], np.asarray(log["y"]) - log["y_est"])


def distance_travelled_m(log: dict) -> np.ndarray:
    """Cumulative length of the true path at each tick (m), 0 at the first tick."""
    x = np.asarray(log["x"], dtype=float)
    y = np.asarray(log["y"], dtype=float)
    if x.size == 0:
        return x
    step = np.hypot(np.diff(x), np.diff(y))
    return np.concatenate(([0.0], np.cumsum(step)))


def path_error_m(log: dict) -> np.ndarray:
    """Distance from the true position to the route the reference traced (m), per tick.

    The route is the polyline through the reference positions (``x_ref``, ``y_ref``) of the run,
    so lagging behind the reference along the route is not counted, leaving it sideways is.
    """
    return distance_to_polyline_m(log["x"], log["y"], log["x_ref"], log["y_ref"])


def final_lateral_error_m(log: dict) -> float:
    """|Y - Y_dest| at the end of the run: the paper's Fig. 9 error (m).

    Y_dest is the reference's last y (the route's end); Y the true y at the last tick.
    """
    return float(abs(np.asarray(log["y"])[-1] - np.asarray(log["y_ref"])[-1]))


def finite_or_none(x):
    """JSON has no NaN: map non-finite floats to None (recursively through dicts and lists)."""
    if isinstance(x, dict):
        return {k: finite_or_none(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [finite_or_none(v) for v in x]
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(float(x)) else None
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


__all__ = ["WHEELS", "LOG_COLUMNS", "INTEGER_PREFIXES", "is_integer_column", "column_order", "tracking_error_m",
           "odometry_error_m", "distance_travelled_m", "distance_to_polyline_m", "path_error_m",
           "final_lateral_error_m", "finite_or_none", "rms", "mean_std", "improvement_pct", "improvement_ci95",
           "improvement_summary", "BOOTSTRAP_RESAMPLES", "BOOTSTRAP_SEED"]
