"""Statistics over runs and seeds, the one place for them: mean and sample standard deviation,
RMS, the time a distance settles within a tolerance, and the improvement of one arm over another
with its paired bootstrap interval.

Used by the paper reproduction (:mod:`mecanav.paper`) and the benchmarks (:mod:`mecanav.bench`).
"""

from __future__ import annotations

import numpy as np

BOOTSTRAP_RESAMPLES = 4000
BOOTSTRAP_SEED = 20260101


def mean_std(values, *, count: bool = False) -> dict:
    """``{mean, std}`` of the values (``n`` too with ``count``); std is the sample standard
    deviation (ddof=1), 0 for one value; mean and std are None when there are no values."""
    v = np.asarray(list(values) if not isinstance(values, np.ndarray) else values, dtype=float)
    if v.size == 0:
        out: dict = {"mean": None, "std": None}
    else:
        out = {"mean": float(np.mean(v)), "std": float(np.std(v, ddof=1)) if v.size > 1 else 0.0}
    if count:
        out["n"] = int(v.size)
    return out


def rms(a) -> float:
    """Root mean square (NaN for no values)."""
    a = np.asarray(a, dtype=float)
    return float(np.sqrt(np.mean(a * a))) if a.size else float("nan")


def improvement_pct(baseline, improved) -> float:
    """100 (1 - mean(improved) / mean(baseline)): how much smaller the improved arm's mean error is."""
    b = float(np.mean(baseline))
    i = float(np.mean(improved))
    if b == 0.0:
        return float("nan")
    return 100.0 * (1.0 - i / b)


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


def settle_time(t: np.ndarray, dist: np.ndarray, tol: float) -> float | None:
    """First time from which ``dist`` stays <= tol until the end (None if it ends outside)."""
    inside = np.asarray(dist) <= tol
    if inside.size == 0 or not inside[-1]:
        return None
    if inside.all():
        return float(t[0])
    last_out = len(inside) - 1 - int(np.argmax(~inside[::-1]))
    return float(t[last_out + 1])
