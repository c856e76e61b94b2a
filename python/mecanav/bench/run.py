"""Everything, as ``make bench`` runs it: the selected groups, the machine, the results file."""

from __future__ import annotations

import datetime as _dt
import json
import os
import platform
import time
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from .cbench import MISSING
from .compute import compute_bench
from .estimators import DIAGNOSTIC_METHODS, ODOM_METHODS
from .fused_loop import fused_loop_bench
from .odom import bench_scenarios, fused_goals, odometry_bench, odometry_goals
from .sim import sim_bench
from .tracking import tracking_bench
from .traction import traction_bench


def machine_info() -> dict:
    cpu = ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version(),
            "platform": platform.platform(), "load_avg_1m": os.getloadavg()[0] if hasattr(os, "getloadavg") else None}



def write_results(results: dict, path: Path) -> None:
    """Write atomically (temp file + rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(results, indent=1, sort_keys=False, default=_json_default) + "\n")
    os.replace(tmp, path)


def _json_default(o):
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.floating,)):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(type(o).__name__)



def _section(name: str, fn: Callable[[], dict], log: Callable[[str], None]) -> dict:
    """Run one benchmark group; a missing piece (not built yet) is recorded as unavailable,
    any other exception as failed (and makes the command fail)."""
    import traceback

    t0 = time.perf_counter()
    log(f"bench: {name} ...")
    try:
        res = fn()
    except MISSING as exc:
        res = {"unavailable": f"{type(exc).__name__}: {exc}"}
    except Exception as exc:  # noqa: BLE001 - reported, and the command exits non-zero
        res = {"failed": f"{type(exc).__name__}: {exc}", "traceback": traceback.format_exc()}
    res["wall_s"] = time.perf_counter() - t0
    log(f"bench: {name} done in {res['wall_s']:.1f} s")
    return res


def run_all(*, seeds: int = 20, scenarios: Sequence[str | Path] | None = None, workers: int = 2,
            sections: Sequence[str] = ("odometry", "tracking", "traction", "compute", "sim", "scale"),
            command: str = "", log: Callable[[str], None] = print, callgrind: bool = True) -> dict:
    """Run the selected benchmark groups and return the results dict (see module docstring)."""
    t0 = time.perf_counter()
    results: dict = {
        "date": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        "command": command,
        "machine": machine_info(),
    }
    scen = list(scenarios) if scenarios else bench_scenarios()
    if "odometry" in sections:
        def odo():
            r = odometry_bench(scen, range(1, seeds + 1), workers=workers,
                               methods=ODOM_METHODS + DIAGNOSTIC_METHODS)
            r["goals"] = odometry_goals(r)
            r["fused_goals"] = fused_goals(r)
            r["fused_loop"] = fused_loop_bench(scen, range(1, seeds + 1), workers=workers)
            return r
        results["odometry"] = _section("odometry", odo, log)
    if "tracking" in sections:
        results["tracking"] = _section("tracking", lambda: tracking_bench(workers=workers), log)
    if "traction" in sections:
        results["traction"] = _section("traction", lambda: traction_bench(range(1, seeds + 1), workers=workers), log)
    if "compute" in sections:
        results["compute"] = _section("compute", lambda: compute_bench(callgrind), log)
    if "sim" in sections:
        results["sim"] = _section("sim", sim_bench, log)
    if "scale" in sections:
        from .scale import scale_bench

        results["scale"] = _section("scale", scale_bench, log)
    results["wall_s"] = time.perf_counter() - t0
    return results

