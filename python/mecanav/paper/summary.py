"""summary.json's numbers, computed from the per-run results only (statistics:
:mod:`mecanav.stats`)."""

from __future__ import annotations

from .. import stats
from .experiments import SLIP_METHODS


def _by(results: list, key: str, arm: str) -> list:
    return sorted((r for r in results if r["key"] == key and r["arm"] == arm), key=lambda r: r["seed"])


def summarize(exps: list, results: list, seeds: list) -> dict:
    """summary.json's content, computed from the per-run results only."""
    out = {}
    for e in exps:
        base = _by(results, e.key, "baseline")
        imp = _by(results, e.key, "improved")
        assert [r["seed"] for r in base] == [r["seed"] for r in imp] == list(seeds)
        b = [r["errors"][e.error] for r in base]
        i = [r["errors"][e.error] for r in imp]
        entry = {
            "baseline_error_m": stats.mean_std(b),
            "improved_error_m": stats.mean_std(i),
            "improvement_pct": stats.improvement_summary(b, i),
            "paper_improvement_pct": e.paper_improvement_pct,
            "seeds": list(seeds),
            "conditions": e.conditions,
            "error": e.error_text,
            "baseline": {"label": e.arm("baseline").label, "mode": e.arm("baseline").mode,
                         "per_seed_error_m": b,
                         "arrived": sum(bool(r["metrics"].get("arrived")) for r in base)},
            "improved": {"label": e.arm("improved").label, "mode": e.arm("improved").mode,
                         "per_seed_error_m": i,
                         "arrived": sum(bool(r["metrics"].get("arrived")) for r in imp)},
        }
        if e.key == "fig8_slip_negation":
            bo = [r["errors"]["odom_m"] for r in base]
            io = [r["errors"]["odom_m"] for r in imp]
            entry["odometry_error_m"] = {"baseline": stats.mean_std(bo), "improved": stats.mean_std(io),
                                         "improvement_pct": stats.improvement_summary(bo, io)}
            sides = {}
            for side, flag in (("as_drawn", False), ("mirrored", True)):
                sides[side] = {arm: stats.mean_std([r["errors"][e.error] for r in _by(results, e.key, arm)
                                                       if r["mirrored"] == flag])
                               for arm in [a.name for a in e.arms]}
            entry["by_floor_side"] = sides
            # the odometry replay in the nested-loop runs vs the loop's own estimate (same method)
            chk = [abs(r["replay"]["lsq_gyro"] - r["errors"]["odom_m"]) for r in base if "replay" in r]
            if chk:
                entry["replay_check_m"] = {"max_abs_diff_lsq_gyro_vs_in_loop": max(chk)}
        if e.key == "traction_control":
            bs = [r["errors"]["slip_m"] for r in base]
            is_ = [r["errors"]["slip_m"] for r in imp]
            bt = [r["errors"]["arrive_s"] for r in base]
            it = [r["errors"]["arrive_s"] for r in imp]
            entry["slip_distance_m"] = {"baseline": stats.mean_std(bs), "improved": stats.mean_std(is_),
                                        "improvement_pct": stats.improvement_summary(bs, is_)}
            both = [(x, y) for x, y in zip(bt, it) if x is not None and y is not None]
            entry["time_to_arrive_s"] = {
                "baseline": stats.mean_std([x for x in bt if x is not None]),
                "improved": stats.mean_std([y for y in it if y is not None]),
                "change_pct": stats.improvement_summary([x for x, _ in both], [y for _, y in both]) if both else None,
                "optimum_s": e.optimum_time_s}
            entry["improved"]["mode"] = entry["improved"]["mode"] + " + traction"
        if e.key == "fig10_single_vs_nested":
            entry["max_path_error_m"] = {"baseline": stats.mean_std([r["errors"]["max_path_m"] for r in base]),
                                         "improved": stats.mean_std([r["errors"]["max_path_m"] for r in imp])}
        extras = {}
        for a in e.arms:
            if a.name in ("baseline", "improved"):
                continue
            rr = _by(results, e.key, a.name)
            v = [r["errors"][e.error] for r in rr]
            x = {"label": a.label, "mode": a.mode, "role": a.role, "error_m": stats.mean_std(v),
                 "per_seed_error_m": v, "arrived": sum(bool(r["metrics"].get("arrived")) for r in rr),
                 "position_hz": a.scenario["controller"]["position_hz"]}
            # alt-baseline: how much better the improved arm is than it; alt-improved: how much
            # better it is than the baseline
            x["improvement_pct"] = (stats.improvement_summary(v, i) if a.role == "alt-baseline"
                                    else stats.improvement_summary(b, v))
            if e.key == "fig8_slip_negation":
                x["odometry_error_m"] = stats.mean_std([r["errors"]["odom_m"] for r in rr])
            extras[a.name] = x
        if extras:
            entry["extra_arms"] = extras
        out[e.key] = entry
    out["slip_methods"] = summarize_slip_methods(exps, results, seeds)
    return out


def summarize_slip_methods(exps: list, results: list, seeds: list) -> dict:
    e8 = next(e for e in exps if e.key == "fig8_slip_negation")
    runs = [r for r in results if r["key"] == e8.key and r["arm"] in ("baseline", "improved")]
    runs.sort(key=lambda r: (r["arm"], r["seed"]))
    replayed = all("replay" in r for r in runs) and runs
    methods = {}
    if replayed:
        source = ("the logged encoder counts and gyro readings of every fig8 run (both arms) fed again "
                  "through the core odometry in each mode; error = final odometry position error")
        for key, label, mode in SLIP_METHODS:
            v = [r["replay"][key] for r in runs]
            methods[key] = {"label": label, "odometry_mode": mode, "error_m": stats.mean_std(v),
                            "per_run_error_m": v}
    else:
        # the odometry replay is not available: use the in-loop estimate of the SIL arms that ran
        # each mode (wheels-only has no SIL mode and stays empty)
        source = ("in-loop odometry of the fig8 SIL arms (replay through mecanav.odometry not "
                  "available: " + (runs[0].get("replay_error", "") if runs else "") + ")")
        arm_of = {"lsq_gyro": "baseline", "paper_triplet": "improved", "slip_id": "identifier"}
        for key, label, mode in SLIP_METHODS:
            arm = arm_of.get(key)
            rr = _by(results, e8.key, arm) if arm else []
            v = [r["errors"]["odom_m"] for r in rr]
            methods[key] = {"label": label, "odometry_mode": mode,
                            "error_m": stats.mean_std(v),
                            "per_run_error_m": v}
    ref = methods["lsq_gyro"]["per_run_error_m"]
    for key, m in methods.items():
        v = m["per_run_error_m"]
        if key != "lsq_gyro" and v and len(v) == len(ref):
            m["improvement_vs_lsq_gyro_pct"] = stats.improvement_summary(ref, v)
    return {"methods": methods, "seeds": list(seeds), "conditions": e8.conditions,
            "error": "odometry error at the end of the run (estimated vs true final position)",
            "source": source, "runs": len(runs) if replayed else None}

