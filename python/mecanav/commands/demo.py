"""``mecanav demo --out DIR``: the project's main job, the paper reproduction (what `make demo` runs).

Runs :func:`mecanav.paper.run_paper` with a seed count that finishes in a few minutes on a
two-core machine, then prints where the report is and its table.
"""

from __future__ import annotations

NAME = "demo"
HELP = "reproduce the paper's experiments with a few seeds and print the report's table"

DEMO_SEEDS = 20


def add_arguments(p) -> None:
    p.add_argument("--out", default="build/demo", help="output directory (default: build/demo)")
    p.add_argument("--seeds", type=int, default=DEMO_SEEDS, help=f"number of seeds (default {DEMO_SEEDS})")
    p.add_argument("--jobs", type=int, default=None, help="worker processes (default: the machine's cores)")


def run(args) -> int:
    from pathlib import Path

    from .. import paper

    cmd = f"mecanav paper --out {args.out} --seeds {args.seeds}" + (f" --jobs {args.jobs}" if args.jobs else "")
    print(f"mecanav demo: {cmd}", flush=True)
    res = paper.run_paper(args.out, seeds=args.seeds, jobs=args.jobs, command=cmd)
    out = Path(args.out).absolute()
    print(f"\nreport:  {out / 'report.md'}\n         {out / 'report.html'}\nsummary: {out / 'summary.json'}"
          f"\n({res['summary']['meta']['runs']} runs in {res['wall_time_s']:.1f} s)\n")
    print(res["table"], end="")
    return 0
