"""Running the experiments: one job per (experiment, arm, seed), each simulated in a worker
process, its ``metrics.json`` and ``log.csv`` saved, its errors and decimated curves returned;
the fig8 runs are also replayed through every odometry mode (:mod:`mecanav.replay`)."""

from __future__ import annotations

import functools
import sys
import time
from pathlib import Path

import numpy as np

from .. import analysis, outputs
from ..workers import process_map
from ..replay import OdomInputs, nominal_geometry, replay_errors
from .experiments import SLIP_METHODS, arm_scenario


def sil_runner(scenario: dict, mode: str, seed: int):
    """The default runner: one SIL run (``mecanav.sil.run``)."""
    from .. import sil

    return sil.run(scenario, mode=mode, seed=seed)


def _decimate(n: int, k: int = 800) -> np.ndarray:
    return np.unique(np.linspace(0, n - 1, min(n, k)).round().astype(int)) if n else np.zeros(0, int)


def run_errors(log: dict, metrics: dict, goal) -> dict:
    """Every error the report uses, for one run (m)."""
    y = np.asarray(log["y"], dtype=float)
    return {
        "lateral_end_m": float(abs(y[-1] - goal[1])),
        "rms_path_m": float(metrics["rms_path_error_m"]),
        "max_path_m": float(metrics["max_path_error_m"]),
        "final_m": float(metrics["final_error_m"]),
        "odom_m": float(metrics["odom_final_error_m"]),
        "slip_m": slip_distance_m(log),
        "arrive_s": arrive_time_s(log),
    }


def slip_distance_m(log: dict) -> float:
    """The integral of |slip| over the run, summed over the wheels (the plant's contact slip)."""
    t = np.asarray(log["t"], dtype=float)
    if t.size < 2:
        return 0.0
    dt = float(t[1] - t[0])
    return float(sum(np.sum(np.abs(np.asarray(log[f"slip_true_{w}"], dtype=float))) * dt
                     for w in ("fl", "fr", "rl", "rr")))


def arrive_time_s(log: dict):
    """The first time the controller reported arrival (None when it never did)."""
    arr = np.nonzero(np.asarray(log.get("arrived", []), dtype=float))[0]
    return float(np.asarray(log["t"], dtype=float)[arr[0]]) if arr.size else None



def _job(job, runner=None):
    """One run: simulate, save metrics.json + log.csv, return the numbers and the curves."""
    runner = runner or sil_runner
    t0 = time.perf_counter()
    res = runner(job["scenario"], job["mode"], job["seed"])
    wall = time.perf_counter() - t0
    log, metrics = res.log, dict(res.metrics)
    d = Path(job["tmp_root"]) / job["rel"]
    d.mkdir(parents=True, exist_ok=True)
    info = {"experiment": job["key"], "arm": job["arm"], "mode": job["mode"], "seed": job["seed"],
            "floor_mirrored": job.get("mirrored", False)}
    outputs.write_json(d / "metrics.json", dict(metrics, run=info))
    outputs.write_text(d / "log.csv", outputs.log_csv_text(log))
    goal = job["goal"]
    errs = run_errors(log, metrics, goal)
    x = np.asarray(log["x"], dtype=float)
    y = np.asarray(log["y"], dtype=float)
    t = np.asarray(log["t"], dtype=float)
    dist = analysis.distance_travelled_m(log)
    route = np.array([[job["scenario"]["start"]["x_m"], job["scenario"]["start"]["y_m"]], [goal[0], goal[1]]])
    curves = {
        "lateral_m": np.abs(y - goal[1]),
        "path_m": analysis.distance_to_polyline_m(x, y, route[:, 0], route[:, 1]),
        "odom_m": analysis.odometry_error_m(log),
    }
    idx = _decimate(t.size)
    out = {
        "key": job["key"], "arm": job["arm"], "role": job.get("role", ""), "mirrored": job.get("mirrored", False), "seed": job["seed"], "mode": job["mode"], "rel": job["rel"],
        "metrics": metrics, "errors": errs, "wall_s": wall,
        "x": x[idx], "y": y[idx], "t": t[idx], "dist": dist[idx],
        "curves": {k: v[idx] for k, v in curves.items()},
    }
    if job.get("oscillation"):
        # full-rate heading and one wheel's speed for the fig10 oscillation close-up
        out["osc"] = {"t": t, "y": y, "theta": np.asarray(log["theta"], dtype=float),
                      "rpm_meas_fl": np.asarray(log["rpm_meas_fl"], dtype=float),
                      "rpm_set_fl": np.asarray(log["rpm_set_fl"], dtype=float)}
    if job.get("replay"):
        try:
            inp = OdomInputs.from_log(log, nominal_geometry(job["scenario"]))
            out["replay"] = replay_errors(inp, [(k, m) for k, _, m in SLIP_METHODS])
        except (ImportError, AttributeError, NotImplementedError) as exc:
            out["replay_error"] = f"{type(exc).__name__}: {exc}"
    return out


def _progress(total: int, desc: str):
    from tqdm import tqdm

    tty = sys.stderr.isatty()
    return tqdm(total=total, desc=desc, file=sys.stderr, unit="run", delay=0.0 if tty else 10.0,
                mininterval=0.2 if tty else 10.0, leave=tty, dynamic_ncols=True)


def run_jobs(jobs: list, n_workers: int, runner=None, desc: str = "mecanav paper", backend=None) -> list:
    """Run the jobs, up to ``n_workers`` at once in worker processes, with a progress bar.
    A signal stops the workers at once (see :mod:`mecanav.workers`); the caller's AtomicDir then
    removes everything written. ``backend`` (a :class:`mecanav.scale.Backend`): run the jobs on
    its Dask cluster instead; its workers write the runs' files, so they must see this folder
    (this machine, or a shared file system)."""
    bar = _progress(len(jobs), desc)
    fn = functools.partial(_job, runner=runner)
    try:
        if backend is not None:
            results = backend.map(fn, jobs, on_done=lambda _r: bar.update(1))
        else:
            results = process_map(fn, jobs, n_workers, on_done=lambda _r: bar.update(1))
    finally:
        bar.close()
    return results  # in job order


def make_jobs(exps: list, seeds: list, tmp_root: Path) -> list:
    jobs = []
    for e in exps:
        for a in e.arms:
            for s in seeds:
                jobs.append({
                    "key": e.key, "arm": a.name, "seed": s, "mode": a.mode, "scenario": arm_scenario(e, a, s),
                    "mirrored": bool(e.mirror_even_seeds and s % 2 == 0),
                    "goal": e.goal, "tmp_root": str(tmp_root), "rel": f"runs/{e.key}/{a.name}/seed-{s:03d}",
                    "oscillation": e.key == "fig10_single_vs_nested" and s == seeds[0],
                    "replay": e.key == "fig8_slip_negation" and a.name in ("baseline", "improved"),
                })
    return jobs

