"""``mecanav export RUN_DIR --out DIR [--ros2] [--wpilog] [--scenario FILE]``: a run on disk in
other tools' formats.

RUN_DIR is a run's output (``mecanav run``, ``pil``, or any directory with a ``log.csv`` of the
same columns); DIR, which must not exist yet, receives ``ros2/`` (a ROS 2 bag: ``metadata.yaml``
and an MCAP file) and ``run.wpilog`` (AdvantageScope), or the one asked for. The robot (for the
wheel joint angles) comes from RUN_DIR/scenario.toml or ``--scenario``. Nothing is written when
a check fails (see :mod:`mecanav.exports`).
"""

from __future__ import annotations

from pathlib import Path

from ..errors import InputError

NAME = "export"
HELP = "write a run's log as a ROS 2 bag (MCAP) and/or a WPILib .wpilog for AdvantageScope"


def add_arguments(p) -> None:
    p.add_argument("run_dir", help="a run's output directory (with log.csv)")
    p.add_argument("--out", required=True, help="output directory; must not exist yet")
    p.add_argument("--ros2", action="store_true", help="write the ROS 2 bag DIR/ros2/")
    p.add_argument("--wpilog", action="store_true", help="write DIR/run.wpilog")
    p.add_argument("--scenario", default=None,
                   help="scenario of the run (default: RUN_DIR/scenario.toml; needed for the ROS 2 joint angles)")


def run(args) -> int:
    from .. import exports, outputs, scenario

    ros2, wpi = (args.ros2, args.wpilog) if (args.ros2 or args.wpilog) else (True, True)
    src = Path(args.run_dir)
    log_path = src / "log.csv"
    if not log_path.is_file():
        raise InputError("run_dir", args.run_dir, "a run's output directory with a log.csv", f"{log_path} is missing")
    out = Path(args.out)
    if out.exists() or out.is_symlink():
        raise InputError("--out", args.out, "a path that does not exist yet", "it exists; nothing was written")
    sc = None
    if ros2:
        sc_path = Path(args.scenario) if args.scenario else src / "scenario.toml"
        if not sc_path.is_file():
            raise InputError("--scenario" if args.scenario else "run_dir", str(sc_path),
                             "a scenario file (its robot gives the wheel joint angles of the ROS 2 bag)",
                             "it is missing; give one with --scenario")
        sc = scenario.load(sc_path)
    try:
        log = outputs.read_log_csv(log_path)
    except ValueError as exc:
        raise InputError(str(log_path), "unreadable", "a log.csv of numbers under one header line", str(exc)) from None
    info = {"source": str(log_path)}
    exports.check(log, sc, ros2=ros2, wpilog_=wpi, where=str(log_path))
    with outputs.AtomicDir(out, "--out") as tmp:
        written = exports.write_exports(tmp, log, sc, ros2=ros2, wpilog=wpi, info=info, where=str(log_path))
    print(f"wrote {out}: " + ", ".join(written))
    return 0
