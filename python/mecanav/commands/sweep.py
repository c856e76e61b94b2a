"""``mecanav sweep SPEC.toml --out DIR [--scheduler tcp://HOST:PORT] [--jobs N]``."""

from __future__ import annotations

NAME = "sweep"
HELP = "run a grid or random sweep of scenario, robot and controller parameters and seeds (SIL, on Dask)"


def add_arguments(p) -> None:
    p.add_argument("spec", metavar="SPEC.toml", help="the sweep spec (docs/scale.md)")
    p.add_argument("--out", required=True, help="output directory (new, empty, or a previous output's); "
                                                "finished runs are kept in DIR.state and skipped on rerun")
    p.add_argument("--scheduler", default=None,
                   help="'local' (default: a local Dask cluster on this machine's cores) or tcp://HOST:PORT")
    p.add_argument("--jobs", type=int, default=None, help="local cluster: worker processes (default: the cores)")


def run(args) -> int:
    from ..scale.backend import check_scheduler
    from ..scale.sweep import run_sweep

    check_scheduler(args.scheduler)
    cmd = f"mecanav sweep {args.spec} --out {args.out}" + (f" --scheduler {args.scheduler}" if args.scheduler else "")
    res = run_sweep(args.spec, args.out, scheduler=args.scheduler, jobs=args.jobs, command=cmd)
    m = res["meta"]
    print(f"{m['runs']} runs ({m['failed']} failed) in {m['wall_time_s']:.1f} s; report: {args.out}/report.md, "
          f"rows: {args.out}/results.parquet")
    return 0
