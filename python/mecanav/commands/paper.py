"""``mecanav paper --out DIR [--seeds N] [--jobs J] [--arithmetic float|fixed]``: the paper's experiments, report in DIR."""

from __future__ import annotations

import os

NAME = "paper"
HELP = "reproduce the paper's experiments (Fig. 8, 9, 10, slip methods) over seeds; write a report"


def add_arguments(p) -> None:
    from ..paper import DEFAULT_SEEDS

    p.add_argument("--out", required=True, help="output directory (new, empty, or a previous report's)")
    p.add_argument("--seeds", type=int, default=DEFAULT_SEEDS,
                   help=f"number of seeds, 1..1000 (default {DEFAULT_SEEDS}); seeds 1..N for every arm")
    p.add_argument("--arithmetic", choices=("float", "fixed"), default="float",
                   help="the master's maths: the core's float modules (default) or the fixed-point "
                        "twins the ATmega2560 firmware runs")
    p.add_argument("--jobs", type=int, default=None,
                   help=f"worker processes (default: the machine's cores, {os.cpu_count()})")
    p.add_argument("--scheduler", default=None,
                   help="run on Dask: 'local' (a local cluster of --jobs workers) or tcp://HOST:PORT (its "
                        "workers must see --out: this machine or a shared file system); default: worker processes")


def run(args) -> int:
    from .. import paper

    cmd = (f"mecanav paper --out {args.out} --seeds {args.seeds}" + (f" --jobs {args.jobs}" if args.jobs else "")
           + (f" --arithmetic {args.arithmetic}" if args.arithmetic != "float" else "")
           + (f" --scheduler {args.scheduler}" if args.scheduler else ""))
    cfg = paper.PaperConfig(arithmetic=args.arithmetic)
    res = paper.run_paper(args.out, seeds=args.seeds, jobs=args.jobs, cfg=cfg, command=cmd, scheduler=args.scheduler)
    print(f"report: {res['report']}  (and report.html, summary.json; {res['wall_time_s']:.1f} s)")
    print(res["table"], end="")
    return 0
