"""``mecanav plant-check``: run the plant's physics checks and print measured vs closed form.

The same checks are asserted by the test suites (tests/c/plant, tests/python/test_plant.py);
this prints the numbers. Exit status 1 when a check is outside its tolerance.
"""

from __future__ import annotations

NAME = "plant-check"
HELP = "run the plant's physics validations and print measured vs expected figures"


def add_arguments(p) -> None:
    p.add_argument("checks", nargs="*", help="checks to run (default: all)")


def run(args) -> int:
    from ..errors import InputError
    from .. import plant_validation as pv

    for n in args.checks:
        if n not in pv.CHECKS:
            raise InputError("check", n, ", ".join(pv.CHECKS))
    rows = pv.validate(args.checks or None)
    print(pv.format_table(rows))
    return 0 if all(r.ok for r in rows) else 1
