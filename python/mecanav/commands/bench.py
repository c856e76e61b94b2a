"""``mecanav bench``: benchmarks against WPILib and the paper's method; table + results JSON."""

from __future__ import annotations

import os
import sys

from ..errors import InputError

NAME = "bench"
HELP = "run the benchmarks (odometry under slip, path following, traction control, compute, simulation speed, scale on Dask)"
SECTIONS = ("odometry", "tracking", "traction", "compute", "sim", "scale")


def add_arguments(p) -> None:
    p.add_argument("--out", default="bench/results.json", help="results file (default: bench/results.json)")
    p.add_argument("--seeds", type=int, default=20, help="seeds per odometry and traction scenario (default: 20)")
    p.add_argument("--workers", type=int, default=2, help="worker processes (default: 2)")
    p.add_argument("--only", action="append", choices=SECTIONS, help="run only this group (repeatable)")
    p.add_argument("--scenario", action="append", help="odometry scenario file (repeatable; default: bench/scenarios/*.toml)")


def run(args) -> int:
    from .. import bench

    if args.seeds < 1 or args.seeds > 1000:
        raise InputError("--seeds", args.seeds, "an integer 1..1000")
    if args.workers < 1 or args.workers > 64:
        raise InputError("--workers", args.workers, "an integer 1..64")
    from pathlib import Path

    out = Path(args.out)
    if out.is_dir():
        raise InputError("--out", args.out, "a results file path (this is a directory)")
    parent = out.absolute().parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir() or not os.access(parent, os.W_OK | os.X_OK):
        raise InputError("--out", args.out, "a file under a writable directory", f"{parent} is not one")
    command = "mecanav bench " + " ".join(sys.argv[2:]) if len(sys.argv) > 1 else "mecanav bench"
    res = bench.run_all(seeds=args.seeds, scenarios=args.scenario, workers=args.workers,
                        sections=tuple(args.only or SECTIONS), command=command.strip(),
                        log=lambda s: print(s, file=sys.stderr, flush=True))
    bench.write_results(res, args.out)
    print(bench.format_table(res))
    print(f"\nresults written to {args.out}")
    failed = [k for k in SECTIONS if isinstance(res.get(k), dict) and "failed" in res[k]]
    for k in failed:
        print(f"mecanav bench: {k} failed: {res[k]['failed']}", file=sys.stderr)
    return 1 if failed else 0
