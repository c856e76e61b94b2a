"""The whole reproduction: :func:`run_paper` runs every experiment and writes the report."""

from __future__ import annotations

import contextlib
import dataclasses
import os
import time
from pathlib import Path

import numpy as np

from .. import outputs
from .. import report as rp
from .document import CI_METHOD, build_report, text_table
from .experiments import PaperConfig, experiments, mirrored
from .figures import figures
from .runs import make_jobs, run_jobs
from .summary import summarize

DEFAULT_SEEDS = 10


def scenario_toml(sc: dict) -> str:
    """A scenario dict (the shape :mod:`mecanav.scenario` reads) as TOML text."""
    return outputs.toml_text(sc)


def run_paper(out_dir, seeds: int = DEFAULT_SEEDS, jobs: int | None = None, cfg: PaperConfig | None = None,
              runner=None, command: str | None = None, scheduler: str | None = None) -> dict:
    """Run every experiment over ``seeds`` seeds and write the report into ``out_dir``.

    Returns ``{"summary": ..., "table": text, "report": path}``. ``runner(scenario, mode, seed)``
    replaces the SIL (tests); it must be picklable when ``jobs > 1``. ``scheduler``: ``"local"``
    (a local Dask cluster of ``jobs`` workers) or ``tcp://HOST:PORT`` runs the jobs on Dask
    (:mod:`mecanav.scale.backend`); default: this machine's worker processes.
    """
    from ..errors import InputError

    if not isinstance(seeds, int) or seeds < 1 or seeds > 1000:
        raise InputError("--seeds", seeds, "an integer from 1 to 1000")
    jobs = jobs if jobs is not None else (os.cpu_count() or 1)
    if not isinstance(jobs, int) or jobs < 1 or jobs > 256:
        raise InputError("--jobs", jobs, "an integer from 1 to 256")
    cfg = cfg or PaperConfig()
    exps = experiments(cfg)
    if runner is None:  # validate every scenario before anything runs
        from .. import scenario as _sc

        for e in exps:
            for a in e.arms:
                _sc.from_dict(a.scenario).with_overrides(mode=a.mode)
    seed_list = list(range(1, seeds + 1))
    backend = None
    if scheduler is not None:
        from ..scale.backend import check_scheduler, open_backend

        check_scheduler(scheduler)
        backend = open_backend(None if scheduler == "local" else scheduler, jobs)
    t0 = time.perf_counter()
    with contextlib.ExitStack() as stack:
        if backend is not None:
            stack.enter_context(backend)  # closed at the end (not after a signal: see Backend)
        tmp = stack.enter_context(outputs.AtomicDir(out_dir))
        js = make_jobs(exps, seed_list, tmp)
        results = run_jobs(js, min(jobs, len(js)), runner, backend=backend)
        for e in exps:
            for a in e.arms:
                p = tmp / "runs" / e.key / a.name
                outputs.write_text(p / "scenario.toml", scenario_toml(a.scenario))
                if e.mirror_even_seeds:
                    outputs.write_text(p / "scenario_mirrored.toml", scenario_toml(mirrored(a.scenario)))
            outputs.write_text(tmp / "runs" / e.key / "scenario.toml", scenario_toml(e.arm("improved").scenario))
        summary = summarize(exps, results, seed_list)
        wall = time.perf_counter() - t0
        meta = {"command": command or f"mecanav paper --out {out_dir} --seeds {seeds} --jobs {jobs}",
                "seeds": seeds, "jobs": jobs, "n_runs": len(results), "wall_time_s": wall,
                "version": __import__("mecanav").__version__}
        summary["meta"] = {"seeds": seed_list, "jobs": jobs, "runs": len(results), "wall_time_s": wall,
                           "ci_method": CI_METHOD, "mecanav_version": meta["version"],
                           "config": dataclasses.asdict(cfg),
                           "single_loop_rate_hz": cfg.single_rate(),
                           "sim_realtime_factor_mean": float(np.nanmean(
                               [r["metrics"].get("sim_realtime_factor", np.nan) for r in results]))}
        figs = figures(exps, results)
        (tmp / "figures").mkdir(exist_ok=True)
        outputs.write_figures(tmp, {p: f for p, (f, _) in figs.items()})
        doc = build_report(exps, summary, figs, cfg, meta)
        outputs.write_text(tmp / "report.md", rp.to_markdown(doc))
        outputs.write_text(tmp / "report.html", rp.to_html(doc))
        outputs.write_json(tmp / "summary.json", summary)
        table = text_table(exps, summary)
    return {"summary": summary, "table": table, "report": Path(out_dir) / "report.md",
            "wall_time_s": wall}
