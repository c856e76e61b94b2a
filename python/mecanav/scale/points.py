"""One run of a sweep or a tune: a scenario with parameters set, one seed, in the SIL.

A *point* is a plain dict (picklable, JSON-able) so that any Dask worker can run it with only the
installed package: ``{"scenario": <scenario dict>, "seed": int, "mode": str | None,
"params": {dotted key: value}, "labels": {...}}``. :func:`run_point` never raises for a failed
run: it returns the error in the row, so one bad run does not stop a sweep.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import time
from typing import Any

import numpy as np

from ..stats import settle_time

METRICS = ("final_error_m", "final_heading_error_rad", "rms_path_error_m", "max_path_error_m",
           "odom_final_error_m", "time_to_arrive_s", "arrived", "duration_s")


def set_key(data: dict, key: str, value: Any) -> None:
    """Set a dotted key (``speeds.v_max_mps``, ``robot.motor.resistance_ohm``) in a scenario dict."""
    parts = key.split(".")
    d = data
    for p in parts[:-1]:
        nxt = d.get(p)
        if not isinstance(nxt, dict):
            nxt = {}
            d[p] = nxt
        d = nxt
    d[parts[-1]] = value


def apply_params(scenario: dict, params: dict, robot_sections: dict | None) -> dict:
    """A copy of ``scenario`` with ``params`` set. Robot keys (``robot.SECTION.KEY``) turn the
    scenario's robot into an inline table of all its parameters (``robot_sections``) first."""
    d = copy.deepcopy(scenario)
    if any(k.startswith("robot.") for k in params):
        d["robot"] = copy.deepcopy(robot_sections) if robot_sections is not None else {}
        if not isinstance(d["robot"], dict):
            d["robot"] = {}
    for k, v in params.items():
        if k.startswith("robot."):
            set_key(d["robot"], k[len("robot."):], v)
        else:
            set_key(d, k, v)
    return d


def point_key(point: dict) -> str:
    """A stable name for a point (its content's hash): finished points are found again by it."""
    blob = json.dumps({k: point[k] for k in ("scenario", "seed", "mode", "params")}, sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:20]


def run_point(point: dict) -> dict:
    """Run one point in the SIL; returns ``{"key", "seed", "mode", "params", "labels", metrics...,
    "error", "wall_s"}`` (``error`` None when the run worked)."""
    from .. import scenario as _scenario
    from .. import sil

    row: dict[str, Any] = {"key": point_key(point), "seed": int(point["seed"]), "mode": point.get("mode"),
                           "params": dict(point.get("params", {})), "labels": dict(point.get("labels", {})),
                           "error": None}
    t0 = time.perf_counter()
    try:
        sc = _scenario.from_dict(point["scenario"], name=point["scenario"].get("name"))
        r = sil.run(sc, mode=point.get("mode"), seed=int(point["seed"]))
        m = dict(r.metrics)
        gx, gy, _ = sc.waypoints[-1]
        # as the tracking benchmark: first time from which the ESTIMATE stays within tolerance_m
        dist = np.hypot(r.log["x_est"] - gx, r.log["y_est"] - gy)
        m["time_to_arrive_s"] = settle_time(r.log["t"], dist, sc.data["route"]["tolerance_m"])
        row["mode"] = r.mode
        for k in METRICS:
            v = m.get(k)
            row[k] = (bool(v) if k == "arrived" else
                      (None if v is None or (isinstance(v, float) and not math.isfinite(v)) else float(v)))
    except Exception as exc:  # noqa: BLE001 - recorded in the row; the sweep goes on
        row["error"] = f"{type(exc).__name__}: {exc}"
        for k in METRICS:
            row[k] = False if k == "arrived" else None
    row["wall_s"] = time.perf_counter() - t0
    return row
