"""``mecanav tune``: an Optuna search of the nested loop's gains over a scenario ensemble, on Dask.

Each trial sets the gains (a scenario's ``[gains]`` table, the SIL's override of
robots/controller.toml) on every run of the training ensemble and scores them with

    cost(run) = final_error_m + time_weight_m_per_s * T + not_arrived_penalty_m * (not arrived)

(T: time to arrive, or the run's whole duration if it never arrives; a run that fails counts as
not arrived with 1 m of final error), the objective being the mean cost over the ensemble. The
first trial is today's hand-set gains when they lie inside the searched ranges. The best trial is
then run on the validation ensemble (seeds and floors the search never saw) beside the hand-set
gains, and the paired improvement with its 95 % bootstrap interval is reported. The tuned gains are
written as a complete ``controller.toml`` (robots/controller.toml with the tuned values): the one
source the firmware, the SIL and the PIL build from.
"""

from __future__ import annotations

import contextlib
import hashlib

import re
import sys
import time
from pathlib import Path

import numpy as np

from .. import outputs
from .. import report as rp
from ..stats import improvement_summary, mean_std
from .backend import LazyBackend, check_scheduler, open_backend
from .spec import TUNABLE, TuneSpec, load_tune_spec
from .state import RunStore, state_dir
from .sweep import run_many, write_parquet

FAILED_RUN_ERROR_M = 1.0


def run_cost(row: dict, spec: TuneSpec) -> float:
    if row.get("error") is not None or row.get("final_error_m") is None:
        return FAILED_RUN_ERROR_M + spec.not_arrived_penalty_m + spec.time_weight_m_per_s * (row.get("duration_s") or 0.0)
    t = row.get("time_to_arrive_s")
    arrived = t is not None
    return (row["final_error_m"] + spec.time_weight_m_per_s * (t if arrived else (row.get("duration_s") or 0.0))
            + (0.0 if arrived else spec.not_arrived_penalty_m))


def _aggregate(rows: list, spec: TuneSpec) -> dict:
    ok = [r for r in rows if r.get("error") is None]
    arr = [r["time_to_arrive_s"] for r in ok if r.get("time_to_arrive_s") is not None]
    costs = [run_cost(r, spec) for r in rows]
    return {"objective": float(np.mean(costs)), "final_error_m": mean_std([r["final_error_m"] for r in ok]),
            "time_to_arrive_s": mean_std(arr), "arrived": len(arr), "runs": len(rows), "failed": len(rows) - len(ok),
            "costs": costs}


def handset_gains() -> dict:
    from .. import tuning

    t = tuning.load()
    return {k: float(t[sec_key.split(".")[0]][sec_key.split(".")[1]]) for k, (_, sec_key) in TUNABLE.items()}


def controller_toml(gains: dict, note: str) -> str:
    """robots/controller.toml's text with the tuned values (comments kept), checked by mecanav.tuning."""
    from .. import tuning

    text = tuning.CONTROLLER_TOML.read_text()
    lines = text.splitlines()
    section = None
    for i, line in enumerate(lines):
        m = re.match(r"^\[([A-Za-z_]+)\]", line)
        if m:
            section = m.group(1)
            continue
        m = re.match(r"^([A-Za-z_]+)(\s*=\s*)([^#\s]+)(.*)$", line)
        if m and section:
            for k, v in gains.items():
                if TUNABLE[k][1] == f"{section}.{m.group(1)}":
                    lines[i] = f"{m.group(1)}{m.group(2)}{float(v)!r}{m.group(4)}"
    out = "\n".join(lines) + "\n"
    out = f"# Tuned by mecanav tune: {note}\n" + out
    tuning.parse(out, "tuned controller.toml")  # every key present and in range
    return out


def _spec_hash(spec_path: Path) -> str:
    return hashlib.sha256(Path(spec_path).read_bytes()).hexdigest()[:16]


def _figures(tmp: Path, trials: list[dict], doc) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    obj = np.array([t["objective"] for t in trials])
    fig, ax = plt.subplots(figsize=(6, 3.4))
    ax.plot(np.arange(len(obj)), obj, "o", ms=3, label="trial")
    ax.plot(np.arange(len(obj)), np.minimum.accumulate(obj), "-", label="best so far")
    ax.set_xlabel("trial")
    ax.set_ylabel("objective (m)")
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(tmp / "objective_history.png", dpi=110)
    plt.close(fig)
    fe = np.array([t["final_error_m"]["mean"] if t["final_error_m"]["mean"] is not None else np.nan for t in trials])
    ta = np.array([t["time_to_arrive_s"]["mean"] if t["time_to_arrive_s"]["mean"] is not None else np.nan for t in trials])
    front = pareto_front(fe, ta)
    fig, ax = plt.subplots(figsize=(6, 3.6))
    ax.plot(1000 * fe, ta, "o", ms=3, alpha=0.6, label="trials")
    ax.plot(1000 * fe[front], ta[front], "s-", color="C3", label="Pareto front")
    ax.set_xlabel("final error (mm), training mean")
    ax.set_ylabel("time to arrive (s), training mean")
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(tmp / "pareto.png", dpi=110)
    plt.close(fig)
    doc.add(rp.Figure("objective_history.png", "Objective of every trial and the best so far."),
            rp.Figure("pareto.png", "Final error against time to arrive: every trial, and the Pareto front."))


def pareto_front(a: np.ndarray, b: np.ndarray) -> list[int]:
    """Indices of the points no other point beats in both ``a`` and ``b`` (smaller is better),
    sorted by ``a``; NaN points are never on it."""
    idx = [i for i in range(len(a)) if np.isfinite(a[i]) and np.isfinite(b[i])]
    front = [i for i in idx if not any((a[j] <= a[i] and b[j] <= b[i]) and (a[j] < a[i] or b[j] < b[i]) for j in idx)]
    return sorted(front, key=lambda i: (a[i], b[i]))


def run_tune(spec_path, out_dir, *, scheduler: str | None = None, jobs: int | None = None, command: str = "",
             backend=None) -> dict:
    import optuna

    spec = load_tune_spec(spec_path)
    outputs.check_destination(out_dir)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    sdir = state_dir(out_dir)
    sdir.mkdir(parents=True, exist_ok=True)
    storage = f"sqlite:///{sdir / 'study.db'}"
    name = f"mecanav-tune-{_spec_hash(spec_path)}"
    study = optuna.create_study(study_name=name, storage=storage, load_if_exists=True, direction="minimize",
                                sampler=optuna.samplers.TPESampler(seed=spec.sampler_seed))
    hand = handset_gains()
    hand_in = {p.key: hand[p.key] for p in spec.params}
    if not study.trials and all(p.lo <= hand_in[p.key] <= p.hi for p in spec.params):
        study.enqueue_trial(hand_in)
    t0 = time.perf_counter()
    be = backend if backend is not None else (open_backend(scheduler, jobs) if scheduler else LazyBackend(scheduler, jobs))
    store = RunStore(out_dir)
    with contextlib.ExitStack() as stack:
        if backend is None:
            stack.enter_context(be)  # closed at the end, not after a signal (its workers are gone)
        stack.callback(store.close)
        where = be.describe()
        done = len([t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE])
        print(f"mecanav tune: {spec.trials} trials of {len(spec.train)} runs ({done} done before) on {where}",
              file=sys.stderr)
        for n in range(done, spec.trials):
            trial = study.ask()
            gains = {p.key: trial.suggest_float(p.key, p.lo, p.hi, log=p.log) for p in spec.params}
            rows = run_many(spec.train.points(gains), be, store, f"trial {n + 1}/{spec.trials}")
            agg = _aggregate(rows, spec)
            for k in ("final_error_m", "time_to_arrive_s"):
                trial.set_user_attr(k, agg[k])
            trial.set_user_attr("arrived", agg["arrived"])
            trial.set_user_attr("failed", agg["failed"])
            study.tell(trial, agg["objective"])
        best = study.best_trial
        best_gains = {p.key: float(best.params[p.key]) for p in spec.params}
        val_hand = run_many(spec.validation.points({}), be, store, "validation: hand-set gains")
        val_best = run_many(spec.validation.points(best_gains), be, store, "validation: tuned gains")
    wall = time.perf_counter() - t0
    trials = [{"number": t.number, "params": dict(t.params), "objective": float(t.value),
               "final_error_m": t.user_attrs.get("final_error_m"), "time_to_arrive_s": t.user_attrs.get("time_to_arrive_s"),
               "arrived": t.user_attrs.get("arrived"), "failed": t.user_attrs.get("failed")}
              for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE][: spec.trials]
    try:
        importances = {k: float(v) for k, v in optuna.importance.get_param_importances(study).items()}
    except (RuntimeError, ValueError) as exc:  # too few trials
        importances = {"unavailable": str(exc)}
    a_hand, a_best = _aggregate(val_hand, spec), _aggregate(val_best, spec)
    imp = improvement_summary(a_hand["costs"], a_best["costs"])
    def final_error(r: dict) -> float:  # a failed run counts as FAILED_RUN_ERROR_M (as in run_cost)
        return FAILED_RUN_ERROR_M if r["final_error_m"] is None else r["final_error_m"]

    imp_fe = improvement_summary([final_error(r) for r in val_hand], [final_error(r) for r in val_best])
    note = f"spec {Path(spec_path).name}, best of {len(trials)} trials (trial {best.number})"
    toml = controller_toml(best_gains, note)
    summary = {"meta": {"command": command, "spec": str(Path(spec_path).absolute()), "backend": where,
                        "wall_time_s": wall, "trials": len(trials), "train_runs_per_trial": len(spec.train),
                        "validation_runs": len(spec.validation), "study": name, "state": str(sdir)},
               "objective": {"time_weight_m_per_s": spec.time_weight_m_per_s,
                             "not_arrived_penalty_m": spec.not_arrived_penalty_m},
               "handset_gains": hand_in, "tuned_gains": best_gains, "best_trial": best.number,
               "best_objective_train": float(best.value), "importances": importances,
               "validation": {"handset": {k: v for k, v in a_hand.items() if k != "costs"},
                              "tuned": {k: v for k, v in a_best.items() if k != "costs"},
                              "objective_improvement_pct": imp, "final_error_improvement_pct": imp_fe}}
    doc = _report(spec, summary, trials, command)
    with outputs.AtomicDir(out_dir) as tmp:
        outputs.write_text(tmp / "controller.toml", toml)
        outputs.write_json(tmp / "summary.json", summary)
        write_parquet(tmp / "trials.parquet", [{"number": t["number"], **{f"param.{k}": v for k, v in t["params"].items()},
                                                "objective": t["objective"],
                                                "final_error_m": (t["final_error_m"] or {}).get("mean"),
                                                "time_to_arrive_s": (t["time_to_arrive_s"] or {}).get("mean"),
                                                "arrived": t["arrived"], "failed": t["failed"]} for t in trials])
        write_parquet(tmp / "validation.parquet",
                      [{"gains": g, "scenario": r["labels"].get("scenario"), "speed_mps": r["labels"].get("speed_mps"),
                        "floor_mu": r["labels"].get("floor_mu"), "seed": r["seed"], "final_error_m": r["final_error_m"],
                        "time_to_arrive_s": r["time_to_arrive_s"], "cost": run_cost(r, spec), "error": r["error"]}
                       for g, rs in (("handset", val_hand), ("tuned", val_best)) for r in rs])
        _figures(tmp, trials, doc)
        outputs.write_text(tmp / "report.md", rp.to_markdown(doc))
        outputs.write_text(tmp / "report.html", rp.to_html(doc))
    return summary


def _pct(p: dict) -> str:
    return f"{p['mean']:+.1f} % (95 % CI {p['ci95_low']:+.1f} .. {p['ci95_high']:+.1f})"


def _report(spec: TuneSpec, s: dict, trials: list, command: str):
    def ens(e) -> str:
        sp = ", ".join("scenario's" if v is None else f"{v:g}" for v in e.speeds_mps)
        fl = ", ".join("scenario's" if v is None else f"{v:g}" for v in e.floors_mu)
        return (f"scenarios {', '.join(sc.name for sc in e.scenarios)}; speeds {sp} m/s; floors mu {fl}; "
                f"{len(e.seeds)} seeds ({e.seeds[0]}..{e.seeds[-1]}); {len(e)} runs")

    v = s["validation"]
    doc = rp.Document("mecanav tune")
    doc.add(rp.Para(f"Command: `{command}`. {s['meta']['trials']} trials on {s['meta']['backend']}, "
                    f"{s['meta']['wall_time_s']:.0f} s."),
            rp.Para(f"Objective (smaller is better): mean over the runs of final error (m) + "
                    f"{spec.time_weight_m_per_s:g} m/s x time to arrive (s; the whole run if it never arrives) + "
                    f"{spec.not_arrived_penalty_m:g} m if it never arrives. Time to arrive: first time from which "
                    "the estimated position stays within the route's tolerance."),
            rp.Bullets([f"training: {ens(spec.train)}", f"validation (never seen by the search): {ens(spec.validation)}"]),
            rp.Heading("Gains"),
            rp.Table(["gain", "range searched", "hand-set", "tuned", "importance"],
                     [[k, f"{p.lo:g} .. {p.hi:g}" + (" (log)" if p.log else ""), f"{s['handset_gains'][k]:g}",
                       f"{s['tuned_gains'][k]:.4g}",
                       f"{s['importances'][k]:.2f}" if isinstance(s["importances"].get(k), float) else "-"]
                      for p in spec.params for k in [p.key]]),
            rp.Heading("Validation: tuned against hand-set gains"),
            rp.Table(["gains", "objective (m)", "final error (mm)", "time to arrive (s)", "arrived", "failed"],
                     [[name, f"{a['objective']:.4f}",
                       f"{1000 * a['final_error_m']['mean']:.1f} ± {1000 * a['final_error_m']['std']:.1f}" if a["final_error_m"]["mean"] is not None else "-",
                       f"{a['time_to_arrive_s']['mean']:.2f} ± {a['time_to_arrive_s']['std']:.2f}" if a["time_to_arrive_s"]["mean"] is not None else "-",
                       f"{a['arrived']}/{a['runs']}", str(a["failed"])]
                      for name, a in (("hand-set", v["handset"]), ("tuned", v["tuned"]))]),
            rp.Para(f"Improvement of the objective on the validation set: {_pct(v['objective_improvement_pct'])}; "
                    f"of the final error: {_pct(v['final_error_improvement_pct'])} (paired over the same runs: "
                    "scenario, speed, floor and seed; percentile bootstrap)."),
            rp.Para("The tuned gains are in `controller.toml` (a complete robots/controller.toml). To use them: copy it "
                    "over robots/controller.toml; the build regenerates core/include/mecanav/tuning.h, so the "
                    "firmware, the SIL and the PIL all run them (`make test` checks they agree)."),
            rp.Heading("Search"))
    return doc


__all__ = ["run_tune", "controller_toml", "run_cost", "pareto_front", "handset_gains"]

