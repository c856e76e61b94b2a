"""Closed loop with the fused estimator: the SIL's ``nested-slip`` (the position controller on
slip-id's odometry) against ``nested-fused`` (the same controller on the fused estimator's pose),
on the odometry benchmark's scenarios and seeds, scored on the plant's true pose: final error
(distance from the true final position to the goal) and path error (RMS distance of the true
positions to the route polyline), each with a paired bootstrap 95 % interval of the improvement."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

from ..stats import improvement_summary, mean_std
from .pool import pool_map

ARMS = ("nested-slip", "nested-fused")
METRICS = ("final_error_m", "rms_path_error_m")


def _job(args) -> dict:
    from .. import sil

    scenario, seed, mode = args
    r = sil.run(str(scenario), mode=mode, seed=seed)
    return {"scenario": Path(str(scenario)).stem, "seed": int(seed), "mode": mode,
            **{k: float(r.metrics[k]) for k in METRICS}}


def fused_loop_bench(scenarios: Sequence[str | Path], seeds: Sequence[int], workers: int = 2) -> dict:
    """Both arms on every (scenario, seed); per scenario each metric's mean per arm and the
    improvement of nested-fused over nested-slip in percent with its paired 95 % interval."""
    jobs = [(s, int(k), m) for s in scenarios for k in seeds for m in ARMS]
    runs = pool_map(_job, jobs, workers)
    out: dict = {"by_scenario": {}, "setup": {"arms": list(ARMS), "seeds": [int(k) for k in seeds],
                                              "improvement": "100 (1 - mean nested-fused / mean nested-slip), paired bootstrap over seeds"}}
    for sc in sorted({r["scenario"] for r in runs}):
        d: dict = {}
        for met in METRICS:
            arms = {m: sorted((r for r in runs if r["scenario"] == sc and r["mode"] == m), key=lambda r: r["seed"]) for m in ARMS}
            base = [r[met] for r in arms["nested-slip"]]
            new = [r[met] for r in arms["nested-fused"]]
            d[met] = {"nested-slip": mean_std(base, count=True), "nested-fused": mean_std(new, count=True),
                      "improvement_pct": improvement_summary(base, new)}
        out["by_scenario"][sc] = d
    return out


def fused_loop_lines(fl: dict) -> list[str]:
    """The printed table of :func:`fused_loop_bench`."""
    if not fl or not fl.get("by_scenario"):
        return []
    out = ["", f"closed loop: nested-slip vs nested-fused (the controller on the fused pose), {len(fl['setup']['seeds'])} seeds,"
           " true final error and RMS path error; improvement with paired bootstrap 95 % interval:", "",
           "| scenario | final m slip | final m fused | improvement % [95 % CI] | path RMS m slip | path RMS m fused | improvement % [95 % CI] |",
           "|---|---:|---:|---|---:|---:|---|"]
    for sc, d in fl["by_scenario"].items():
        cells = []
        for met in METRICS:
            m = d[met]
            im = m["improvement_pct"]
            cells.append(f"{m['nested-slip']['mean']:.4f} | {m['nested-fused']['mean']:.4f} |"
                         f" {im['mean']:.0f} [{im['ci95_low']:.0f}, {im['ci95_high']:.0f}]")
        out.append(f"| {sc} | " + " | ".join(cells) + " |")
    return out
