"""``mecanav characterize``: run the characterization routine (SIL or PIL) or fit robot logs,
write ``fit.json``, ``robot.toml`` (a robot file from the fit) and the logs, all at once.

    mecanav characterize --sil --seed 3 --out build/char
    mecanav characterize LOG.csv [LOG.csv ...] --robot reference --out build/char
"""

from __future__ import annotations

import sys

NAME = "characterize"
HELP = "characterize the drive (kS, kV, kA per axis, radius scale, R, gyro bias, wheel directions) and write a robot file"


def add_arguments(p) -> None:
    p.add_argument("logs", nargs="*", help="robot logs (real-robot CSV with units, or mecanav log.csv)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--sil", action="store_true", help="run the routine in the SIL")
    where.add_argument("--pil", action="store_true", help="run the routine in the PIL (real firmware)")
    p.add_argument("--seed", type=int, default=1, help="seed of the simulated robot (default 1)")
    p.add_argument("--robot", default="reference", help="the robot's nominal file (default reference)")
    p.add_argument("--map", action="append", default=[], metavar="LOGCOL=COLUMN", help="rename a log column")
    p.add_argument("--ignore", action="append", default=[], metavar="COLUMN", help="skip a log column")
    p.add_argument("--counter-bits", type=int, choices=(16, 32), default=None, help="encoder counter width (default: detected)")
    p.add_argument("--jobs", type=int, default=None,
                   help="tests run at a time with --sil/--pil (default: the number of CPUs, at most 6)")
    p.add_argument("--out", required=True, help="output directory")


def run(args) -> int:
    from .. import characterize as C
    from .. import characterize_log as CL
    from .. import outputs
    from ..errors import InputError

    if not (args.sil or args.pil) and not args.logs:
        raise InputError("logs", None, "one or more log files, or --sil / --pil to run the routine")
    dest = outputs.check_destination(args.out)
    if args.sil or args.pil:
        where = "sil" if args.sil else "pil"
        tests = C.routine(args.robot)
        print(f"mecanav characterize: {len(tests)} tests in the {where.upper()}, seed {args.seed}", file=sys.stderr)
        import os
        import time

        jobs = args.jobs if args.jobs is not None else max(1, min(6, os.cpu_count() or 1))
        if jobs < 1:
            raise InputError("--jobs", jobs, "an integer >= 1")
        t0 = time.monotonic()
        logs = C.run_routine(tests, args.seed, where, jobs=jobs,
                             progress=lambda k, n: print(f"  test {k}/{n} done ({time.monotonic() - t0:.0f} s)",
                                                         file=sys.stderr))
    else:
        mapping = CL.parse_mapping(args.map)
        logs = {str(p): CL.read_any(p, mapping, tuple(args.ignore), args.counter_bits) for p in args.logs}
    res = C.fit(logs, args.robot)
    res["log_reports"] = {k: {a: b for a, b in lg.report.items() if a != "estimate"} for k, lg in logs.items()}
    with outputs.AtomicDir(dest) as tmp:
        outputs.write_json(tmp / "fit.json", res)
        if res.get("verdict") == "ok":
            outputs.write_text(tmp / "robot.toml", C.robot_toml_text(res, args.robot))
        (tmp / "logs").mkdir()
        for k, lg in logs.items():
            name = k.replace("/", "_").replace(":", "_")
            outputs.write_text(tmp / "logs" / f"{name}.csv", CL.write_csv_text(lg))
    print(summary(res))
    return 0 if res.get("verdict") == "ok" else 1


def summary(res: dict) -> str:
    from ..characterize import AXES

    lines = [f"verdict: {res.get('verdict')}", f"wheel directions: {res['wheel_directions']['verdict']}"]
    for a in AXES:
        f = res.get(a, {})
        if "kS" in f:
            lines.append(f"{a:8s} " + "  ".join(f"{k} {f[k]['value']:.4g} +- {f[k]['ci95']:.2g} {f[k]['unit']} ({f[k]['verdict']})"
                                              for k in ("kS", "kV", "kA")))
        elif f:
            lines.append(f"{a:8s} {f.get('verdict')}")
    for k in ("radius_scale", "lateral_scale", "gyro_bias", "gyro_scale"):
        f = res.get(k, {})
        if "value" in f:
            lines.append(f"{k}: {f['value']:.6g} +- {f['ci95']:.2g} {f['unit']} ({f['verdict']})")
    tc = res.get("turn_calibration", {}).get("paper_r_m")
    if tc:
        lines.append(f"paper R: {tc['value']:.5f} +- {tc['ci95']:.2g} m ({tc['verdict']})")
    return "\n".join(lines)
