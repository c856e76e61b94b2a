"""The odometry benchmark: every run of every benchmark scenario simulated once by the SIL, the
same logged counts and gyro fed offline to every estimator, errors summarised per method and per
scenario, the identifier's wheel naming scored against the plant's true slip, and the goals."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from ..paths import BENCH_SCENARIO_DIR
from ..replay import OdomGeometry, OdomInputs, nominal_geometry, replay_odometry
from ..result import WHEELS
from ..stats import mean_std
from .estimators import FUSED_METHODS, ODOM_METHODS, SLIP_THRESHOLD_MPS, evaluate_run
from ..replay import replay_fused
from .pool import pool_map

SCENARIO_DIR = BENCH_SCENARIO_DIR


def aggregate_odometry(runs: Sequence[dict], methods: Sequence[str] = ODOM_METHODS,
                       baseline: str = "wpilib") -> dict:
    """Summary per method over runs (each run: {"scenario", "seed", "errors": {method: m}}).

    Returns ``{method: {"error_m": {mean, std, n}, "ratio_vs_wpilib": r}, ..., "by_scenario":
    {scenario: {method: ...}}, "runs": runs}``.

    ``ratio_vs_wpilib`` is the ratio of mean errors over the runs where both the method and the
    baseline produced a number. Per-scenario summaries are under ``by_scenario``.
    """

    def per_method(rs: Sequence[dict]) -> dict:
        res: dict[str, dict] = {}
        base_ok = [r for r in rs if isinstance(r["errors"].get(baseline), (int, float))]
        for m in methods:
            ok = [r for r in rs if isinstance(r["errors"].get(m), (int, float))]
            entry = {"error_m": mean_std((r["errors"][m] for r in ok), count=True)}
            both = [r for r in ok if r in base_ok]
            if both:
                num = np.mean([r["errors"][m] for r in both])
                den = np.mean([r["errors"][baseline] for r in both])
                entry["ratio_vs_wpilib"] = float(num / den) if den > 0 else None
            else:
                entry["ratio_vs_wpilib"] = None
            if len(ok) < len(rs):
                why = {str(r["errors"].get(m, {}).get("unavailable", "?")) for r in rs if r not in ok
                       if isinstance(r["errors"].get(m), dict)}
                entry["unavailable"] = sorted(why)
            res[m] = entry
        return res

    out = per_method(runs)
    scen = sorted({r["scenario"] for r in runs})
    out["by_scenario"] = {s: per_method([r for r in runs if r["scenario"] == s]) for s in scen}
    out["runs"] = list(runs)
    return out



def bench_scenarios() -> list[Path]:
    """The benchmark's scenario files (bench/scenarios/*.toml), sorted."""
    return sorted(SCENARIO_DIR.glob("*.toml"))



def sil_runner(scenario: str | Path, seed: int, mode: str = "nested") -> tuple[dict, OdomGeometry, dict]:
    """One SIL run: its log, the nominal geometry and its metrics."""
    from .. import sil

    res = sil.run(str(scenario), mode=mode, seed=seed)
    return dict(res.log), nominal_geometry(res.scenario), dict(res.metrics)



def slip_naming(log: Mapping[str, np.ndarray], named: Sequence[int], threshold_mps: float = SLIP_THRESHOLD_MPS,
                masks: Sequence[int] | None = None) -> dict:
    """How the identifier's named wheel compares with the plant's true contact slip, per tick
    (rows 1..N-1, the updates): ticks where any wheel slips (|slip| > threshold), where exactly
    one does and was named, where two or more slip at once, and false alarms (a wheel named
    while none slips). With ``masks`` (the wheels each update flagged, bit k = wheel k), also the
    ticks with two or more slipping where the flagged set is exactly the slipping set."""
    slip = np.stack([np.abs(np.asarray(log[f"slip_true_{w}"], dtype=float)) for w in WHEELS], axis=1)[1:]
    named = np.asarray(named[: len(slip)])
    over = slip > threshold_mps
    n_over = over.sum(axis=1)
    single = n_over == 1
    true_wheel = np.where(single, np.argmax(over, axis=1), -1)
    out = {
        "ticks": int(len(slip)),
        "ticks_slipping": int((n_over > 0).sum()),
        "ticks_single_wheel": int(single.sum()),
        "ticks_multi_wheel": int((n_over > 1).sum()),
        "single_named_right": int((single & (named == true_wheel)).sum()),
        "false_alarms": int(((n_over == 0) & (named >= 0)).sum()),
    }
    if masks is not None:
        mk = np.asarray(masks[: len(slip)], dtype=np.int64)
        true_mask = (over * (1 << np.arange(4))).sum(axis=1)
        out["multi_named_right"] = int(((n_over > 1) & (mk == true_mask)).sum())
    return out


def final_nees(inp: OdomInputs, accel: bool) -> float:
    """Normalised estimation error squared of the fused estimator's final pose (x, y, theta):
    e^T P^-1 e with e = true - estimated (heading wrapped), P its pose covariance."""
    covs: list = []
    replay_fused(inp, accel=accel, covs=covs)
    p, P = covs[-1][0], covs[-1][1]
    e = np.asarray(inp.true_final, dtype=float) - p
    e[2] = (e[2] + np.pi) % (2 * np.pi) - np.pi
    return float(e @ np.linalg.solve(P, e))


def nees_band(n_runs: int, dof: int = 3, p: float = 0.95) -> tuple[float, float]:
    """Two-sided chi-square band of the mean NEES over n_runs independent runs of dof each:
    chi2(n dof) quantiles (1 -+ p)/2 divided by n (Wilson-Hilferty: k (1 - 2/(9k) + z sqrt(2/(9k)))^3,
    within 0.2 % of the exact quantile for k >= 30)."""
    from statistics import NormalDist

    k = n_runs * dof
    c = 2.0 / (9.0 * k)

    def q(pp: float) -> float:
        return k * (1.0 - c + NormalDist().inv_cdf(pp) * c ** 0.5) ** 3 / n_runs

    return (float(q((1 - p) / 2)), float(q((1 + p) / 2)))


def aggregate_nees(runs: Sequence[dict]) -> dict:
    """Mean final NEES per scenario and fused method, with the 95 % band and whether it is inside."""
    out: dict = {}
    for sc in sorted({r["scenario"] for r in runs}):
        rs = [r.get("fused_nees") or {} for r in runs if r["scenario"] == sc]
        for m in sorted({k for x in rs for k in x}):
            v = [x[m] for x in rs if m in x]
            lo, hi = nees_band(len(v))
            mean = float(np.mean(v))
            out.setdefault(sc, {})[m] = {"mean_nees": mean, "runs": len(v), "band95": [lo, hi], "inside": lo <= mean <= hi}
    return out


def _odometry_job(args) -> dict:
    runner, scenario, seed, mode, methods = args
    t0 = time.perf_counter()
    log, geom, metrics = runner(scenario, seed, mode)
    t_sim = time.perf_counter() - t0
    inp = OdomInputs.from_log(log, geom, label=f"{Path(str(scenario)).stem}#{seed}")
    errs = evaluate_run(inp, methods)
    naming = None
    if "slip-id" in methods and isinstance(errs.get("slip-id"), float):
        named: list = []
        replay_odometry(inp, "slip-id", trace=named)
        naming = {"slip-id": slip_naming(log, named)}
        for fm, acc in FUSED_METHODS.items():
            if fm in methods and isinstance(errs.get(fm), float):
                tr: list = []
                replay_fused(inp, accel=acc, trace=tr)
                naming[fm] = slip_naming(log, [t[1] for t in tr], masks=[t[0] for t in tr])
    slip = [np.asarray(log[f"slip_true_{w}"], dtype=float) for w in WHEELS if f"slip_true_{w}" in log]
    return {
        "scenario": Path(str(scenario)).stem,
        "seed": int(seed),
        "errors": errs,
        "distance_m": float(np.sum(np.hypot(np.diff(log["x"]), np.diff(log["y"])))),
        "duration_s": float(log["t"][-1] - log["t"][0]),
        "max_slip_mps": float(max((np.max(np.abs(s)) for s in slip), default=0.0)),
        "sim_wall_s": t_sim,
        "sim_realtime_factor": metrics.get("sim_realtime_factor"),
        "slip_naming": naming,
        "fused_nees": {fm: final_nees(inp, acc) for fm, acc in FUSED_METHODS.items()
                       if fm in methods and isinstance(errs.get(fm), float)},
    }


def aggregate_naming(runs: Sequence[dict]) -> dict:
    """Sum of the per-run :func:`slip_naming` counts per scenario (slip-id's at the top level,
    as before; each fused method's under ``by_method``), with the shares."""
    def total(rs):
        tot = {k: int(sum(x[k] for x in rs)) for k in rs[0]}
        sl = max(tot["ticks_slipping"], 1)
        tot["share_multi_wheel"] = tot["ticks_multi_wheel"] / sl
        tot["share_single_named_right"] = tot["single_named_right"] / max(tot["ticks_single_wheel"], 1)
        tot["share_false_alarms"] = tot["false_alarms"] / max(tot["ticks"], 1)
        if "multi_named_right" in tot:
            tot["share_multi_named_right"] = tot["multi_named_right"] / max(tot["ticks_multi_wheel"], 1)
        return tot

    out: dict = {}
    for sc in sorted({r["scenario"] for r in runs}):
        per = [r["slip_naming"] for r in runs if r["scenario"] == sc and r.get("slip_naming")]
        if not per:
            continue
        out[sc] = total([p["slip-id"] for p in per])
        methods = sorted({m for p in per for m in p if m != "slip-id"})
        by = {m: total([p[m] for p in per if m in p]) for m in methods if all(m in p for p in per)}
        if by:
            out[sc]["by_method"] = by
    return out


def odometry_bench(scenarios: Sequence[str | Path], seeds: Sequence[int], *, runner=sil_runner,
                   mode: str = "nested", methods: Sequence[str] = ODOM_METHODS, workers: int = 2) -> dict:
    """Run every (scenario, seed) once and score every method on the same logged data."""
    jobs = [(runner, s, int(seed), mode, tuple(methods)) for s in scenarios for seed in seeds]
    runs = pool_map(_odometry_job, jobs, workers)
    out = aggregate_odometry(runs, methods)
    out["slip_naming"] = aggregate_naming(runs)
    out["fused_nees"] = aggregate_nees(runs)
    out["setup"] = {
        "scenarios": [Path(str(s)).stem for s in scenarios],
        "seeds": [int(s) for s in seeds],
        "sil_mode": mode,
        "error": "distance between the estimator's final position and the plant's true final position",
        "std": "sample standard deviation (ddof=1) over all runs",
        "ratio_vs_wpilib": "mean error / WPILib MecanumDriveOdometry mean error on the same runs",
    }
    return out



def fused_goals(od: dict) -> dict:
    """The fused estimator's goals per scenario: mean error <= 0.2 x WPILib's and <= slip-id's;
    the covariance's mean final NEES inside the chi-square 95 % band; slip naming >= 90 % right
    on single-wheel ticks and false alarms <= 1 % of the ticks (slip-id's naming too)."""
    out: dict = {}
    by = od.get("by_scenario") or {}

    def mean(d, m):
        return (d.get(m) or {}).get("error_m", {}).get("mean")

    for fm in FUSED_METHODS:
        per = {}
        for sc, d in by.items():
            f, w, s = mean(d, fm), mean(d, "wpilib"), mean(d, "slip-id")
            if f is None or not w or s is None:
                continue
            per[sc] = {"vs_wpilib": f / w, "vs_slip_id": f / s if s else None,
                       "le_0.2_wpilib": f / w <= 0.2, "le_slip_id": f <= s}
        if per:
            out[fm] = {"per_scenario": per,
                       "le_0.2_wpilib_in_every_scenario": all(v["le_0.2_wpilib"] for v in per.values()),
                       "le_slip_id_in_every_scenario": all(v["le_slip_id"] for v in per.values())}
    nees = od.get("fused_nees") or {}
    for fm in FUSED_METHODS:
        per = {sc: v[fm] for sc, v in nees.items() if fm in v}
        if per and fm in out:
            out[fm]["nees_inside_band_in_every_scenario"] = all(v["inside"] for v in per.values())
    naming = od.get("slip_naming") or {}
    for m in ("slip-id", *FUSED_METHODS):
        per = {}
        for sc, d in naming.items():
            t = d if m == "slip-id" else (d.get("by_method") or {}).get(m)
            if not t:
                continue
            per[sc] = {"single_named_right": t["share_single_named_right"] if t["ticks_single_wheel"] else None,
                       "false_alarms": t["share_false_alarms"],
                       "multi_named_right": t.get("share_multi_named_right")}
        if per:
            out.setdefault(m, {})["naming"] = {
                "per_scenario": per,
                "met": all((v["single_named_right"] is None or v["single_named_right"] >= 0.9) and v["false_alarms"] <= 0.01
                           for v in per.values())}
    return out


def odometry_goals(od: dict) -> dict:
    """The identifier's goals (docs/bench.md: slip-id's mean error at most 0.2 x WPILib's and
    0.5 x the paper's rule's), computed from the summary."""
    def mean(m):
        return od.get(m, {}).get("error_m", {}).get("mean")

    sid, wp, pp = mean("slip-id"), mean("wpilib"), mean("paper-triplet")
    goals = {}
    per = {}
    for sc, d in (od.get("by_scenario") or {}).items():
        a = d.get("slip-id", {}).get("error_m", {}).get("mean")
        b = d.get("wpilib", {}).get("error_m", {}).get("mean")
        c = d.get("paper-triplet", {}).get("error_m", {}).get("mean")
        per[sc] = {"vs_wpilib": a / b if a is not None and b else None, "vs_paper": a / c if a is not None and c else None}
    if sid is not None and wp:
        goals["slip-id / wpilib"] = {"value": sid / wp, "goal": 0.2, "met": sid / wp <= 0.2}
    if sid is not None and pp:
        goals["slip-id / paper-triplet"] = {"value": sid / pp, "goal": 0.5, "met": sid / pp <= 0.5}
    for k, key, lim in (("slip-id / wpilib", "vs_wpilib", 0.2), ("slip-id / paper-triplet", "vs_paper", 0.5)):
        if k in goals:
            goals[k]["per_scenario"] = {sc: v[key] for sc, v in per.items()}
            goals[k]["met_in_every_scenario"] = all(v[key] is not None and v[key] <= lim for v in per.values())
    return goals

