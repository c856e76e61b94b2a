"""``mecanav connect PORT``: talk to the master board (a real USB serial port or the PIL's
pseudo-terminal): send a goal or waypoints, start, stop, stream telemetry to the terminal, a CSV
log (``--log``) and a live plot (``--plot``). Ctrl-C sends stop and exits.

Examples::

    mecanav connect /dev/ttyUSB0 --goal 2 0 0 --until-arrived --log run.csv
    mecanav connect /dev/pts/5 --waypoint 2 0 0 --waypoint 2 1 0 --mode nested-slip --plot
    mecanav connect /dev/ttyUSB0 --stop
"""

from __future__ import annotations

import math
import os

from ..errors import InputError

NAME = "connect"
HELP = "host link to the master over a serial port: goal, waypoints, start/stop, telemetry"


def add_arguments(p) -> None:
    from ..connect import BAUD, ODOM_MODES

    p.add_argument("port", help="serial port: /dev/ttyUSB0, the PIL's /dev/pts/N, or a pyserial URL")
    p.add_argument("--baud", type=int, default=BAUD, help=f"baud rate (default {BAUD}, the board's)")
    p.add_argument("--goal", nargs=3, type=float, metavar=("X", "Y", "THETA"), help="go to this pose (m, m, rad)")
    p.add_argument("--waypoint", nargs=3, type=float, action="append", metavar=("X", "Y", "THETA"),
                   help="add a waypoint (repeat for a path)")
    p.add_argument("--limits", nargs=4, type=float, metavar=("V", "A", "W", "ALPHA"),
                   help="position-controller limits: m/s, m/s^2, rad/s, rad/s^2 (default: the firmware's)")
    p.add_argument("--start", action="store_true", help="start the stored path (implied by --goal/--waypoint)")
    p.add_argument("--stop", action="store_true", help="stop the robot")
    p.add_argument("--mode", choices=tuple(ODOM_MODES), default="nested-slip", help="odometry mode sent with start")
    p.add_argument("--telemetry-ms", type=int, default=50, help="telemetry period (ms, 0 = off; default 50)")
    p.add_argument("--duration", type=float, default=None,
                   help="stop listening after this many seconds (0 < S <= 86400; default: no limit)")
    p.add_argument("--timeout", type=float, default=None,
                   help="give up (exit 2) when nothing valid has come from the master for this many seconds: "
                        "no telemetry, no acknowledgement (0 < S <= 3600; default 5 s, or 3 x the telemetry "
                        "period if longer)")
    p.add_argument("--until-arrived", action="store_true", help="exit when the master reports arrival")
    p.add_argument("--log", default=None, help="write the telemetry to this CSV file")
    p.add_argument("--plot", action="store_true", help="live plot of the estimated path (matplotlib)")
    p.add_argument("--quiet", action="store_true", help="no telemetry lines on the terminal")
    p.add_argument("--wait", type=float, default=None,
                   help="0..60 seconds to wait after opening the port before sending (default: 2.0 on a real "
                        "port, whose DTR line resets an Arduino-Mega-style board into its boot loader; "
                        "0 on a pseudo-terminal)")


def _time(name: str, v, lo: float, hi: float, lo_open: bool) -> None:
    ok = v is None or (math.isfinite(v) and (v > lo if lo_open else v >= lo) and v <= hi)
    if not ok:
        raise InputError(name, v, f"a time in {'(' if lo_open else '['}{lo:g}, {hi:g}] s")


def run(args) -> int:
    from ..connect import DEFAULT_TIMEOUT_S, HostLink, LivePlot, format_line, session

    if args.goal and args.waypoint:
        raise InputError("--goal", args.goal, "either --goal or --waypoint, not both")
    _time("--duration", args.duration, 0.0, 86400.0, True)
    _time("--wait", args.wait, 0.0, 60.0, False)
    _time("--timeout", args.timeout, 0.0, 3600.0, True)
    if not 0 <= args.telemetry_ms <= 65535:
        raise InputError("--telemetry-ms", args.telemetry_ms, "0..65535 ms (0 = off)")
    timeout = args.timeout if args.timeout is not None else max(DEFAULT_TIMEOUT_S, 3 * args.telemetry_ms / 1000)
    if args.log is not None:
        parent = os.path.dirname(os.path.abspath(args.log))
        if os.path.isdir(args.log):
            raise InputError("--log", args.log, "a file path (this is a directory)")
        if not os.path.isdir(parent):
            raise InputError("--log", args.log, "a file in an existing folder", f"{parent} does not exist")
        if not os.access(parent, os.W_OK | os.X_OK):
            raise InputError("--log", args.log, "a file in a writable folder")
    plot = LivePlot() if args.plot else None
    wait = args.wait if args.wait is not None else (0.0 if str(args.port).startswith(("/dev/pts/", "loop://")) else 2.0)

    def show(t):
        if not args.quiet:
            print(format_line(t), flush=True)
        if plot is not None:
            plot(t)

    with HostLink(args.port, args.baud) as link:
        if wait > 0:
            import time

            time.sleep(wait)
            link.poll()  # drop whatever the boot loader printed
        summary = session(link, goal=args.goal, waypoints=args.waypoint, start=args.start, stop=args.stop,
                          mode=args.mode, telemetry_ms=args.telemetry_ms, duration_s=args.duration,
                          until_arrived=args.until_arrived, on_telemetry=show, log_path=args.log,
                          limits=args.limits, timeout_s=timeout)
    print(f"telemetry frames: {summary['telemetry']}  arrived: {summary['arrived']}  "
          f"acks: {len(summary['acks'])}  rejected frames: {summary['rejected'] or 0}")
    if args.until_arrived and not summary["arrived"]:
        return 1
    return 0
