"""``make bench`` scale section: SIL runs per second on Dask with 1 and 2 local workers, and
Dask's overhead per run against calling the SIL directly — all measured in one invocation.

The runs are :func:`mecanav.scale.points.run_point` on the shipped ``l_route`` scenario,
seeds 1..N (each about a quarter of a second). Each Dask figure is timed from the first
submission to the last result, after a warm-up task per worker (imports); cluster start-up is
reported apart. Overhead = (wall per run on 1 Dask worker) / (wall per run called directly) - 1.
"""

from __future__ import annotations

import time

GOAL_RATIO = 1.8
GOAL_OVERHEAD_PCT = 10.0


def _points(n: int) -> list[dict]:
    from .. import scenario as _scenario
    from ..scale.points import apply_params

    sc = _scenario.load("l_route")
    d = apply_params(sc.to_dict(), {}, sc.robot_params)
    return [{"scenario": d, "seed": s, "mode": None, "params": {}, "labels": {}} for s in range(1, n + 1)]


def scale_bench(runs: int = 30) -> dict:
    from ..scale.backend import open_backend
    from ..scale.points import run_point

    pts = _points(runs)
    run_point(pts[0])  # warm the SIL in this process
    t0 = time.perf_counter()
    direct = [run_point(p) for p in pts]
    t_direct = time.perf_counter() - t0
    out = {"runs": runs, "scenario": "the shipped l_route, seeds 1..N", "direct_s": t_direct,
           "direct_runs_per_s": runs / t_direct}
    rows = {}
    for n in (1, 2):
        t0 = time.perf_counter()
        with open_backend(None, n) as be:
            t_up = time.perf_counter() - t0
            be.map(run_point, pts[:n] * 2)  # warm-up: every worker imports the package and the SIL
            t0 = time.perf_counter()
            res = be.map(run_point, pts)
            t = time.perf_counter() - t0
        same = all(a["final_error_m"] == b["final_error_m"] for a, b in zip(direct, res))
        rows[n] = {"workers": n, "wall_s": t, "runs_per_s": runs / t, "startup_s": t_up, "same_results": same}
    out["dask"] = [rows[1], rows[2]]
    out["ratio_2_over_1"] = rows[2]["runs_per_s"] / rows[1]["runs_per_s"]
    out["overhead_pct"] = 100.0 * (rows[1]["wall_s"] / t_direct - 1.0)
    out["goals"] = {"ratio": {"value": out["ratio_2_over_1"], "goal": f">= {GOAL_RATIO}",
                              "met": out["ratio_2_over_1"] >= GOAL_RATIO},
                    "overhead": {"value": out["overhead_pct"], "goal": f"<= {GOAL_OVERHEAD_PCT} %",
                                 "met": out["overhead_pct"] <= GOAL_OVERHEAD_PCT}}
    out["same_results"] = all(r["same_results"] for r in rows.values())
    return out


def scale_table(sc: dict) -> list[str]:
    lines = ["### Scale (Dask, local workers)", "",
             f"{sc['runs']} SIL runs ({sc['scenario']}); each figure timed from the first submission to the last "
             "result, after a warm-up; cluster start-up apart.", "",
             "| what | runs/s | wall s | start-up s | results equal direct |", "|---|---:|---:|---:|---|",
             f"| SIL called directly (1 core) | {sc['direct_runs_per_s']:.1f} | {sc['direct_s']:.2f} | - | - |"]
    for r in sc["dask"]:
        lines.append(f"| Dask, {r['workers']} worker{'s' if r['workers'] > 1 else ''} | {r['runs_per_s']:.1f} |"
                     f" {r['wall_s']:.2f} | {r['startup_s']:.1f} | {r['same_results']} |")
    g = sc["goals"]
    lines += ["", f"- 2 workers / 1 worker: {sc['ratio_2_over_1']:.2f} (goal {g['ratio']['goal']}): "
                  f"{'MET' if g['ratio']['met'] else 'NOT MET'}",
              f"- Dask overhead per run against the direct call: {sc['overhead_pct']:+.1f} % (goal {g['overhead']['goal']}): "
              f"{'MET' if g['overhead']['met'] else 'NOT MET'}"]
    return lines
