"""``mecanav robot [ROBOT]``: check a robot file and print every plant parameter it gives.

ROBOT is a name (``robots/<name>.toml``, default ``reference``) or a path. Bad keys, types or
ranges exit with status 2 and a message naming the key, its value and the allowed range.
"""

from __future__ import annotations

NAME = "robot"
HELP = "check a robot TOML file and print its plant parameters with units, ranges and sources"


def add_arguments(p) -> None:
    p.add_argument("robot", nargs="?", default="reference", help="robot name or path (default: reference)")
    p.add_argument("--changed", action="store_true", help="print only values that differ from the reference robot")


def run(args) -> int:
    from .. import robot

    params = robot.load_robot(args.robot)
    ref = robot.default_params()
    rows = []
    for info in robot.param_table():
        v = robot.get_param(params, info.key)
        r = robot.get_param(ref, info.key)
        if args.changed and v == r:
            continue
        mark = "" if v == r else "  (reference %g)" % r
        rows.append(f"{info.key:<34} {v:>14.6g} {info.unit:<16} {info.source}{mark}")
    print(f"robot {args.robot}: {len(rows)} parameter(s) shown, all within their ranges")
    print("\n".join(rows))
    return 0
