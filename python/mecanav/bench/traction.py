"""Traction control: the same robot, floor and seeds with and without it (``controller.traction``),
in the SIL, nested-slip controller (mecanav's identifier) in both arms, scored on the plant's
truth: final error, time to arrive, slip distance (the integral of |slip| over the run, summed over
the wheels), max path error; the paired bootstrap interval of each change; the goals of the traction
experiment against the physical optimum time of each route (docs/derivations/traction.md)."""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from ..result import WHEELS
from ..stats import mean_std, improvement_summary
from .pool import pool_map

G_MPS2 = 9.80665
C45 = math.cos(math.pi / 4)
LX_M, LY_M = 0.22, 0.25  # reference robot (robots/reference.toml): half wheelbase, half track
WHEEL_XY = {"fl": (LX_M, LY_M), "fr": (LX_M, -LY_M), "rl": (-LX_M, LY_M), "rr": (-LX_M, -LY_M)}

TRACTION_MODE = "nested-slip"
GOAL_FINAL_ERROR_M = 0.02
GOAL_SLIP_REDUCTION_PCT = 80.0
GOAL_TIME_OVER_OPTIMUM = 1.15


def _patch(x0, x1, y0, y1, mu):
    return {"x_min_m": x0, "x_max_m": x1, "y_min_m": y0, "y_max_m": y1, "mu": mu}


#: The experiment's scenarios: the four the traction goals name, and a sanity check on a route,
#: floor and speed they do not name (a diagonal, where the mecanum bound is 0.5 mu g).
TRACTION_SCENARIOS: dict[str, dict] = {
    "patch_accel": {
        "description": "4 m straight at 2 m/s asking 4 m/s^2 on mu 0.6; mu 0.15 under the left wheels where it accelerates",
        "floor": {"mu": 0.6, "patch": [_patch(-0.5, 1.0, 0.1, 0.6, 0.15)]},
        "route": {"goal": [4.0, 0.0, 0.0]},
        "speeds": {"v_max_mps": 2.0, "a_max_mps2": 4.0},
    },
    "patch_brake": {
        "description": "the same with the patch where it brakes (x 2.8 .. 4.6 m)",
        "floor": {"mu": 0.6, "patch": [_patch(2.8, 4.6, 0.1, 0.6, 0.15)]},
        "route": {"goal": [4.0, 0.0, 0.0]},
        "speeds": {"v_max_mps": 2.0, "a_max_mps2": 4.0},
    },
    "strafe_patch": {
        "description": "1.5 m strafe then 2 m ahead at 2 m/s asking 4 m/s^2 on mu 0.6; the strafe starts with every wheel on mu 0.15",
        "floor": {"mu": 0.6, "patch": [_patch(-0.6, 0.6, -0.6, 0.6, 0.15)]},
        "route": {"waypoints": [[0.0, 1.5, 0.0], [2.0, 1.5, 0.0]]},
        "speeds": {"v_max_mps": 2.0, "a_max_mps2": 4.0},
    },
    "uniform_mu03": {
        "description": "4 m straight at 2 m/s asking 4 m/s^2 on a uniform mu 0.3 floor",
        "floor": {"mu": 0.3},
        "route": {"goal": [4.0, 0.0, 0.0]},
        "speeds": {"v_max_mps": 2.0, "a_max_mps2": 4.0},
    },
    "sanity_diagonal": {
        "description": "sanity check (not a named goal): 3 m diagonally at 1.5 m/s asking 3 m/s^2 on mu 0.4",
        "floor": {"mu": 0.4},
        "route": {"goal": [3.0 * C45, 3.0 * C45, 0.0]},
        "speeds": {"v_max_mps": 1.5, "a_max_mps2": 3.0},
    },
}
GOAL_SCENARIOS = ("patch_accel", "patch_brake", "strafe_patch", "uniform_mu03")


def traction_scenario(name: str, seed: int, traction: bool) -> dict:
    """The scenario one arm runs (both arms: the same robot, floor, route, speeds and seed)."""
    s = TRACTION_SCENARIOS[name]
    return {
        "name": f"traction_{name}", "description": s["description"], "seed": int(seed),
        "duration_s": 12.0, "robot": "reference", "floor": s["floor"], "route": s["route"],
        "speeds": s["speeds"], "controller": {"mode": TRACTION_MODE, "traction": bool(traction)},
    }


def _mu_at(floor: dict, x: float, y: float) -> float:
    """The floor's mu at a point, as the plant looks it up (the last patch containing it wins)."""
    for p in reversed(floor.get("patch", [])):
        if p["x_min_m"] <= x <= p["x_max_m"] and p["y_min_m"] <= y <= p["y_max_m"]:
            return p["mu"]
    return floor["mu"]


def floor_bound_mps2(floor: dict, x: float, y: float, ux: float, uy: float) -> float:
    """The largest acceleration along (ux, uy) (robot frame = field frame, heading 0) without yaw
    or sideways drift, from the mu under each wheel (docs/derivations/traction.md): straight
    c g (min(mu_FL, mu_FR) + min(mu_RL, mu_RR)) / 2, sideways c g (min(mu_FL, mu_RL) +
    min(mu_FR, mu_RR)) / 2, in between the mecanum factor 1 / (|cos| + |sin|) on the smaller."""
    mu = {w: _mu_at(floor, x + dx, y + dy) for w, (dx, dy) in WHEEL_XY.items()}
    ahead = (min(mu["fl"], mu["fr"]) + min(mu["rl"], mu["rr"])) / 2
    side = (min(mu["fl"], mu["rl"]) + min(mu["fr"], mu["rr"])) / 2
    ax, ay = abs(ux), abs(uy)
    mu_eff = ahead if ay < 1e-9 else side if ax < 1e-9 else min(ahead, side)
    return C45 * G_MPS2 * mu_eff / (ax + ay)


def optimum_time_s(name: str, ds_m: float = 0.001) -> float:
    """The route driven at the acceleration the floor can give: per leg (stop at each waypoint:
    the benchmark's corners are 90 degrees), the fastest speed profile v(s) <= v_max with
    |dv/dt| <= the floor's bound at that point (forward pass accelerating, backward pass braking)."""
    s = TRACTION_SCENARIOS[name]
    wps = s["route"]["waypoints"] if "waypoints" in s["route"] else [s["route"]["goal"]]
    v_max = s["speeds"]["v_max_mps"]
    a_route = s["speeds"]["a_max_mps2"]
    total, p0 = 0.0, (0.0, 0.0)
    for w in wps:
        dx, dy = w[0] - p0[0], w[1] - p0[1]
        length = math.hypot(dx, dy)
        ux, uy = dx / length, dy / length
        n = max(2, int(math.ceil(length / ds_m)))
        sg = np.linspace(0.0, length, n + 1)
        a = np.array([min(a_route, floor_bound_mps2(s["floor"], p0[0] + ux * q, p0[1] + uy * q, ux, uy)) for q in sg])
        h = length / n
        vf = np.zeros(n + 1)
        for k in range(n):
            vf[k + 1] = min(v_max, math.sqrt(vf[k] ** 2 + 2 * a[k] * h))
        vb = np.zeros(n + 1)
        for k in range(n, 0, -1):
            vb[k - 1] = min(v_max, math.sqrt(vb[k] ** 2 + 2 * a[k] * h))
        v = np.minimum(vf, vb)
        vm = 0.5 * (v[1:] + v[:-1])
        total += float(np.sum(h / np.maximum(vm, 1e-9)))
        p0 = (w[0], w[1])
    return total


def run_figures(name: str, seed: int, traction: bool) -> dict:
    """One run's figures from the plant's truth."""
    from .. import sil

    res = sil.run(traction_scenario(name, seed, traction))
    log = res.log
    t = np.asarray(log["t"])
    dt = float(t[1] - t[0])
    slip = float(sum(np.sum(np.abs(log[f"slip_true_{w}"])) * dt for w in WHEELS))
    arrived = np.nonzero(np.asarray(log["arrived"]))[0]
    out = {
        "scenario": name, "seed": int(seed), "traction": bool(traction),
        "final_error_m": float(res.metrics["final_error_m"]),
        "time_to_arrive_s": float(t[arrived[0]]) if arrived.size else None,
        "slip_distance_m": slip,
        "max_path_error_m": float(res.metrics["max_path_error_m"]),
    }
    if traction:
        out["a_grip_end_mps2"] = float(log["a_grip"][-1])
        out["mu_est_end"] = float(log["mu_est"][-1])
        out["a_grip_min_mps2"] = float(np.min(log["a_grip"]))
    return out


def _job(j):
    return run_figures(*j)


FIGURES = ("final_error_m", "time_to_arrive_s", "slip_distance_m", "max_path_error_m")


def summarize(runs: Sequence[dict], name: str) -> dict:
    base = sorted((r for r in runs if r["scenario"] == name and not r["traction"]), key=lambda r: r["seed"])
    trc = sorted((r for r in runs if r["scenario"] == name and r["traction"]), key=lambda r: r["seed"])
    assert [r["seed"] for r in base] == [r["seed"] for r in trc]
    out: dict = {"description": TRACTION_SCENARIOS[name]["description"], "seeds": len(base),
                 "optimum_time_s": optimum_time_s(name)}
    for f in FIGURES:
        b = [r[f] for r in base]
        i = [r[f] for r in trc]
        both = [(x, y) for x, y in zip(b, i) if x is not None and y is not None]
        entry = {"without": mean_std([x for x in b if x is not None], count=True),
                 "with": mean_std([y for y in i if y is not None], count=True)}
        if f == "time_to_arrive_s":
            entry["arrived"] = {"without": sum(x is not None for x in b), "with": sum(y is not None for y in i)}
        if both:
            entry["change_pct"] = improvement_summary([x for x, _ in both], [y for _, y in both])
        out[f] = entry
    out["mu_est_end"] = mean_std([r["mu_est_end"] for r in trc], count=True)
    out["a_grip_end_mps2"] = mean_std([r["a_grip_end_mps2"] for r in trc], count=True)
    t_with = out["time_to_arrive_s"]["with"]["mean"]
    all_arrived = out["time_to_arrive_s"]["arrived"]["with"] == len(trc)
    out["goals"] = {
        "final_error_m": {"goal": GOAL_FINAL_ERROR_M, "value": out["final_error_m"]["with"]["mean"],
                          "met": bool(out["final_error_m"]["with"]["mean"] <= GOAL_FINAL_ERROR_M)},
        "slip_reduction_pct": {"goal": GOAL_SLIP_REDUCTION_PCT,
                               "value": out["slip_distance_m"]["change_pct"]["mean"],
                               "met": bool(out["slip_distance_m"]["change_pct"]["mean"] >= GOAL_SLIP_REDUCTION_PCT)},
        "time_over_optimum": {"goal": GOAL_TIME_OVER_OPTIMUM,
                              "value": t_with / out["optimum_time_s"] if all_arrived else None,
                              "met": bool(all_arrived and t_with <= GOAL_TIME_OVER_OPTIMUM * out["optimum_time_s"])},
    }
    return out


def traction_bench(seeds: Sequence[int] = range(1, 21), workers: int = 2,
                   scenarios: Sequence[str] = tuple(TRACTION_SCENARIOS)) -> dict:
    """Every scenario x seed x arm; per scenario the summaries and goals; the runs."""
    jobs = [(n, s, t) for n in scenarios for s in seeds for t in (False, True)]
    runs = pool_map(_job, jobs, workers)
    by = {n: summarize(runs, n) for n in scenarios}
    goals = {n: by[n]["goals"] for n in scenarios if n in GOAL_SCENARIOS}
    return {"mode": TRACTION_MODE, "scenarios": by, "goals_met": {
        k: all(g[k]["met"] for g in goals.values()) for k in ("final_error_m", "slip_reduction_pct", "time_over_optimum")},
        "runs": runs}
