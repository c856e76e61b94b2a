"""``mecanav sweep``: every point of a spec run in the SIL on Dask; one Parquet row per run."""

from __future__ import annotations

import contextlib
import sys
import time
from pathlib import Path

import numpy as np

from .. import outputs
from .. import report as rp
from ..stats import mean_std
from .backend import LazyBackend, check_scheduler, open_backend
from .points import METRICS, run_point
from .spec import SweepSpec, load_sweep_spec
from .state import RunStore


def progress_bar(total: int, desc: str, initial: int = 0):
    from tqdm import tqdm

    tty = sys.stderr.isatty()
    return tqdm(total=total, initial=initial, desc=desc, file=sys.stderr, unit="run", delay=0.0 if tty else 5.0,
                mininterval=0.2 if tty else 10.0, leave=tty, dynamic_ncols=True)


def run_many(points: list, backend, store: RunStore, desc: str) -> list:
    """Rows for ``points`` in order: those the store holds, the rest run on ``backend`` (each
    stored as it finishes)."""
    from .points import point_key

    done = store.load()
    rows: list = [done.get(point_key(p)) for p in points]
    todo = [i for i, r in enumerate(rows) if r is None]
    bar = progress_bar(len(points), desc, initial=len(points) - len(todo))

    def finished(row):
        store.append(row)
        bar.update(1)

    try:
        new = backend.map(run_point, [points[i] for i in todo], on_done=finished) if todo else []
    finally:
        bar.close()
        store.close()
    for i, r in zip(todo, new):
        rows[i] = r
    for p, r in zip(points, rows):  # labels follow the spec that asked (a reused row may have others)
        r["labels"] = dict(p.get("labels", {}))
    return rows


def flat_rows(rows: list, param_keys: list[str]) -> list[dict]:
    out = []
    for r in rows:
        d = {"point": r["labels"].get("point"), "scenario": r["labels"].get("scenario"), "mode": r["mode"],
             "seed": r["seed"]}
        for k in param_keys:
            d[k] = r["params"].get(k)
        for k in METRICS:
            d[k] = r.get(k)
        d["error"] = r.get("error")
        d["wall_s"] = r.get("wall_s")
        d["key"] = r["key"]
        out.append(d)
    return out


def write_parquet(path: Path, table_rows: list[dict]) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    tbl = pa.Table.from_pylist(table_rows)
    tmp = Path(str(path) + ".part")
    pq.write_table(tbl, tmp)
    with open(tmp, "rb") as f:
        import os

        os.fsync(f.fileno())
    tmp.replace(path)


def summarize(flat: list[dict], param_keys: list[str]) -> list[dict]:
    groups: dict = {}
    for r in flat:
        k = (r["point"], r["scenario"], r["mode"])
        groups.setdefault(k, []).append(r)
    out = []
    for (pt, scen, mode), rs in groups.items():
        ok = [r for r in rs if r["error"] is None]
        arr = [r["time_to_arrive_s"] for r in ok if r["time_to_arrive_s"] is not None]
        out.append({"point": pt, "scenario": scen, "mode": mode, **{k: rs[0][k] for k in param_keys},
                    "runs": len(rs), "failed": len(rs) - len(ok),
                    "final_error_m": mean_std([r["final_error_m"] for r in ok]),
                    "max_path_error_m": mean_std([r["max_path_error_m"] for r in ok]),
                    "time_to_arrive_s": mean_std(arr), "arrived": len(arr)})
    return out


def _fmt(ms: dict, scale: float = 1.0, nd: int = 1) -> str:
    if ms["mean"] is None:
        return "-"
    return f"{ms['mean'] * scale:.{nd}f} ± {ms['std'] * scale:.{nd}f}"


def _fig_param(summary: list[dict], key: str):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.6))
    for scen in sorted({s["scenario"] for s in summary}):
        for mode in sorted({str(s["mode"]) for s in summary}):
            ss = [s for s in summary if s["scenario"] == scen and str(s["mode"]) == mode and s["final_error_m"]["mean"] is not None]
            if not ss:
                continue
            by: dict = {}
            for s in ss:
                by.setdefault(s[key], []).append(s["final_error_m"]["mean"])
            xs = sorted(by)
            ax.plot(xs, [1000 * float(np.mean(by[x])) for x in xs], "o-", label=f"{scen} {mode}" if mode != "None" else scen)
    ax.set_xlabel(key)
    ax.set_ylabel("final error (mm), mean over seeds")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def run_sweep(spec_path, out_dir, *, scheduler: str | None = None, jobs: int | None = None,
              command: str = "", backend=None) -> dict:
    """Run every point of the spec and write ``results.parquet``, ``summary.json``, ``report.md``,
    ``report.html`` and one plot per parameter into ``out_dir`` (atomically). Returns the summary."""
    spec: SweepSpec = load_sweep_spec(spec_path)
    outputs.check_destination(out_dir)
    points = spec.points()
    param_keys = [p.key for p in spec.params]
    t0 = time.perf_counter()
    be = backend if backend is not None else (open_backend(scheduler, jobs) if scheduler else LazyBackend(scheduler, jobs))
    with contextlib.ExitStack() as stack:
        if backend is None:
            stack.enter_context(be)  # closed at the end, not after a signal (its workers are gone)
        where = be.describe()
        print(f"mecanav sweep: {len(points)} runs on {where}", file=sys.stderr)
        rows = run_many(points, be, RunStore(out_dir), "mecanav sweep")
    wall = time.perf_counter() - t0
    flat = flat_rows(rows, param_keys)
    summary = summarize(flat, param_keys)
    n_fail = sum(1 for r in flat if r["error"] is not None)
    meta = {"command": command, "spec": str(Path(spec_path).absolute()), "runs": len(flat), "failed": n_fail,
            "backend": where, "wall_time_s": wall, "sampler": spec.sampler, "seeds": spec.seeds,
            "parameters": param_keys}
    doc = rp.Document("mecanav sweep")
    doc.add(rp.Para(f"Command: `{command}`. {len(flat)} runs ({n_fail} failed) on {where}, {wall:.1f} s. "
                    f"Sampler: {spec.sampler}; seeds: {len(spec.seeds)}."),
            rp.Para("Final error: true distance from the goal at the end. Time to arrive: first time from "
                    "which the estimated position stays within the route's tolerance (runs that never "
                    "arrive are left out of its mean; `arrived` counts them). Means over seeds ± sample std."))
    hdr = ["point", "scenario", "mode", *param_keys, "runs", "failed", "final error (mm)", "max path error (mm)",
           "time to arrive (s)", "arrived"]
    rows_md = []
    for s in summary:
        rows_md.append([str(s["point"]), s["scenario"], str(s["mode"] or "scenario's"),
                        *[f"{s[k]:.4g}" if isinstance(s[k], float) else str(s[k]) for k in param_keys],
                        str(s["runs"]), str(s["failed"]), _fmt(s["final_error_m"], 1000), _fmt(s["max_path_error_m"], 1000),
                        _fmt(s["time_to_arrive_s"], 1, 2), f"{s['arrived']}/{s['runs'] - s['failed']}"])
    doc.add(rp.Heading("Results"), rp.Table(hdr, rows_md))
    fails = [r for r in flat if r["error"] is not None]
    if fails:
        doc.add(rp.Heading("Failed runs"),
                rp.Table(["point", "scenario", "seed", "error"], [[str(r["point"]), r["scenario"], str(r["seed"]), r["error"]] for r in fails[:50]]))
    with outputs.AtomicDir(out_dir) as tmp:
        write_parquet(tmp / "results.parquet", flat)
        outputs.write_json(tmp / "summary.json", {"meta": meta, "summary": summary})
        for k in param_keys[:8]:
            if any(isinstance(s[k], (int, float)) and not isinstance(s[k], bool) for s in summary):
                fig = _fig_param(summary, k)
                name = f"final_error_vs_{k.replace('.', '_')}.png"
                fig.savefig(tmp / name, dpi=110)
                import matplotlib.pyplot as plt

                plt.close(fig)
                doc.add(rp.Figure(name, f"Final error against {k} (mean over seeds)."))
        outputs.write_text(tmp / "report.md", rp.to_markdown(doc))
        outputs.write_text(tmp / "report.html", rp.to_html(doc))
    return {"meta": meta, "summary": summary, "rows": flat}


__all__ = ["run_sweep", "run_many", "progress_bar"]
