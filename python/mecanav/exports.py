"""The other tools' formats of a run: a ROS 2 bag (:mod:`mecanav.ros2bag`) and a WPILib data log
(:mod:`mecanav.wpilog`), from a run just simulated (``mecanav run``/``pil`` with ``--ros2``,
``--wpilog``) or from a run directory on disk (``mecanav export``).

Every check is made before anything is written: the log's timestamps (``t``: present, finite,
>= 0, non-decreasing), the log columns each message or entry needs, the scenario the joint
angles need (the robot's encoder and gear: counts per wheel turn). The files are written into a
directory that :class:`mecanav.outputs.AtomicDir` swaps into place whole, so a refused or
interrupted export leaves nothing behind.
"""

from __future__ import annotations

from pathlib import Path

from . import ros2bag, wpilog
from .errors import InputError

ROS2_DIR = "ros2"
WPILOG_FILE = "run.wpilog"


def counts_per_wheel_rev(scenario, where: str = "scenario") -> float:
    """Decoded encoder counts per wheel turn of the scenario's robot, as its odometry sees them
    (:func:`mecanav.replay.nominal_geometry`)."""
    from . import replay

    if scenario is None:
        raise InputError(where, None, "a scenario (its robot's encoder and gear give the wheel joint angles "
                                      "of /joint_states)", "none was given")
    return float(replay.nominal_geometry(scenario).counts_per_wheel_rev)


def check(log: dict, scenario, *, ros2: bool, wpilog_: bool, where: str = "log") -> float | None:
    """Everything the exports need, checked up front; the counts per wheel turn (ROS 2) or None."""
    ros2bag.check_timestamps(log, where)
    if ros2:
        ros2bag.check_columns(log, ros2bag.NEEDED_COLUMNS, "ROS 2", where, types=ros2bag.TOPICS)
    if wpilog_:
        ros2bag.check_columns(log, {n: e[2] for n, e in wpilog.ENTRIES.items()}, "WPILib log entry", where,
                              types={n: e[0] for n, e in wpilog.ENTRIES.items()})
    return counts_per_wheel_rev(scenario) if ros2 else None


def write_exports(directory, log: dict, scenario, *, ros2: bool = True, wpilog: bool = True,
                  info: dict | None = None, where: str = "log") -> list[str]:
    """Write ``ros2/`` and/or ``run.wpilog`` into ``directory``; returns the names written."""
    from . import wpilog as _wpilog

    d = Path(directory)
    cpr = check(log, scenario, ros2=ros2, wpilog_=wpilog, where=where)
    written = []
    if ros2:
        ros2bag.write_bag(d / ROS2_DIR, log, cpr, info)
        written.append(ROS2_DIR)
    if wpilog:
        _wpilog.write_wpilog(d / WPILOG_FILE, log, info)
        written.append(WPILOG_FILE)
    return written
