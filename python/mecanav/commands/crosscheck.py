"""``mecanav crosscheck``: the plant against MuJoCo with explicit rollers (docs/mujoco.md).

Runs the open-loop duty profiles through both engines and writes ``crosscheck.md`` (the table),
``crosscheck.json`` and ``crosscheck.png`` (chassis speeds and slips of both) under ``--out``.
A missed goal is reported (the table says which, docs/mujoco.md why); with --strict it also gives
exit status 1.
"""

from __future__ import annotations

NAME = "crosscheck"
HELP = "compare the plant with a MuJoCo model with explicit rollers on the same duty profiles"


def add_arguments(p) -> None:
    p.add_argument("profiles", nargs="*", help="profiles to run (default: all)")
    p.add_argument("--out", default="build/crosscheck", help="output folder (default: build/crosscheck)")
    p.add_argument("--no-plot", action="store_true", help="skip crosscheck.png")
    p.add_argument("--strict", action="store_true", help="exit status 1 when a goal is missed")


def run(args) -> int:
    from pathlib import Path

    from .. import crosscheck as cc
    from ..errors import InputError

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InputError("--out", args.out, "a folder (this is a file)")
    rows, traces = cc.run(args.profiles or None, keep_traces=not args.no_plot)
    cc.write(rows, traces, out)
    print(cc.format_report(rows))
    print(f"\nwritten to {out}/crosscheck.md, crosscheck.json" + ("" if args.no_plot else ", crosscheck.png"))
    missed = not all(all(r.verdicts.values()) for r in rows)
    return 1 if (missed and args.strict) else 0
