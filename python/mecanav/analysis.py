"""Quantities computed from a run's log: errors, distance travelled, summary statistics.

Everything here is plain numpy on the log columns of :class:`mecanav.result.RunResult` (``t``,
``x``, ``y``, ``x_est``, ``x_ref``, ...). Nothing draws; :mod:`mecanav.plots` draws what these
functions return. :mod:`mecanav.paper` uses the statistics at the bottom for its table.
"""

from __future__ import annotations

import math

import numpy as np

WHEELS = ("fl", "fr", "rl", "rr")

#: log.csv columns in file order (issue 4). Columns named ``enc_*`` and ``slip_flag_*`` are integers.
LOG_COLUMNS = (
    ["t", "x", "y", "theta", "x_est", "y_est", "theta_est", "x_ref", "y_ref", "theta_ref"]
    + [f"enc_{w}" for w in WHEELS]
    + ["gyro_rate"]
    + [f"rpm_set_{w}" for w in WHEELS]
    + [f"rpm_meas_{w}" for w in WHEELS]
    + [f"slip_true_{w}" for w in WHEELS]
    + [f"slip_flag_{w}" for w in WHEELS]
)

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


def rms(a) -> float:
    a = np.asarray(a, dtype=float)
    return float(np.sqrt(np.mean(a * a))) if a.size else float("nan")


# --- statistics over seeds --------------------------------------------------------------------


def mean_std(values) -> dict:
    """``{mean, std}`` of per-seed values; std is the sample standard deviation (ddof=1), 0 for one value."""
    v = np.asarray(values, dtype=float)
    if v.size == 0:
        return {"mean": float("nan"), "std": float("nan")}
    std = float(np.std(v, ddof=1)) if v.size > 1 else 0.0
    return {"mean": float(np.mean(v)), "std": std}


def improvement_pct(baseline, improved) -> float:
    """100 (1 - mean(improved) / mean(baseline)): how much smaller the improved arm's mean error is."""
    b = float(np.mean(baseline))
    i = float(np.mean(improved))
    if b == 0.0:
        return float("nan")
    return 100.0 * (1.0 - i / b)


BOOTSTRAP_RESAMPLES = 4000
BOOTSTRAP_SEED = 20260101


def improvement_ci95(baseline, improved, resamples: int = BOOTSTRAP_RESAMPLES, seed: int = BOOTSTRAP_SEED):
    """95 % paired percentile-bootstrap interval of :func:`improvement_pct` over seeds.

    Seeds are resampled with replacement as pairs (the same seed's baseline and improved runs stay
    together, since both arms share robot, floor and noise), the improvement of each resample's
    means is computed, and the 2.5 % and 97.5 % percentiles are returned. With one seed the
    interval is the point itself. The generator is seeded, so the interval is reproducible.
    """
    b = np.asarray(baseline, dtype=float)
    i = np.asarray(improved, dtype=float)
    if b.shape != i.shape or b.size == 0:
        raise ValueError("baseline and improved need the same non-zero number of seeds")
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, b.size, size=(resamples, b.size))
    mb = b[idx].mean(axis=1)
    mi = i[idx].mean(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        pct = 100.0 * (1.0 - mi / mb)
    pct = pct[np.isfinite(pct)]
    if pct.size == 0:
        return float("nan"), float("nan")
    lo, hi = np.percentile(pct, [2.5, 97.5])
    return float(lo), float(hi)


def improvement_summary(baseline, improved) -> dict:
    """``{mean, ci95_low, ci95_high}`` of the improvement in percent (see :func:`improvement_ci95`)."""
    lo, hi = improvement_ci95(baseline, improved)
    return {"mean": improvement_pct(baseline, improved), "ci95_low": lo, "ci95_high": hi}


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
