"""``mecanav tune SPEC.toml --out DIR [--scheduler tcp://HOST:PORT] [--jobs N]``."""

from __future__ import annotations

NAME = "tune"
HELP = "tune the nested loop's gains over a scenario ensemble (Optuna, on Dask); validate on held-out runs"


def add_arguments(p) -> None:
    p.add_argument("spec", metavar="SPEC.toml", help="the tune spec (docs/scale.md)")
    p.add_argument("--out", required=True, help="output directory (new, empty, or a previous output's); the "
                                                "Optuna study and finished runs are kept in DIR.state (resumable)")
    p.add_argument("--scheduler", default=None,
                   help="'local' (default: a local Dask cluster on this machine's cores) or tcp://HOST:PORT")
    p.add_argument("--jobs", type=int, default=None, help="local cluster: worker processes (default: the cores)")


def run(args) -> int:
    from ..scale.backend import check_scheduler
    from ..scale.tune import run_tune

    check_scheduler(args.scheduler)
    cmd = f"mecanav tune {args.spec} --out {args.out}" + (f" --scheduler {args.scheduler}" if args.scheduler else "")
    s = run_tune(args.spec, args.out, scheduler=args.scheduler, jobs=args.jobs, command=cmd)
    v = s["validation"]["objective_improvement_pct"]
    print(f"tuned gains: {s['tuned_gains']}")
    print(f"validation objective: hand-set {s['validation']['handset']['objective']:.4f} -> tuned "
          f"{s['validation']['tuned']['objective']:.4f} ({v['mean']:+.1f} %, 95 % CI {v['ci95_low']:+.1f} .. "
          f"{v['ci95_high']:+.1f}); {args.out}/controller.toml, {args.out}/report.md")
    return 0
