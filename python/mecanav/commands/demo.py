"""``mecanav demo``: the project's main job (the paper reproduction once it exists)."""

from __future__ import annotations

NAME = "demo"
HELP = "run the project's main demonstration and write a report"


def add_arguments(p) -> None:
    p.add_argument("--out", default="build/demo", help="output directory (default: build/demo)")


def run(args) -> int:
    print("mecanav demo: nothing to run yet", flush=True)
    return 1
