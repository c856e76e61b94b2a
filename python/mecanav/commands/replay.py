"""``mecanav replay LOG --robot ROBOT --out DIR``: every odometry mode of the core replayed on a
log (real-robot CSV or mecanav log.csv): per-mode trajectories (CSV), each wheel's slip events,
a path plot and, where the log has ground truth, the error table per mode."""

from __future__ import annotations

NAME = "replay"
HELP = "replay a robot log through every odometry mode: trajectories, slip events, error table"


def add_arguments(p) -> None:
    p.add_argument("log", help="robot log (real-robot CSV with units, or mecanav log.csv)")
    p.add_argument("--robot", default="reference", help="the robot's nominal file (default reference)")
    p.add_argument("--map", action="append", default=[], metavar="LOGCOL=COLUMN", help="rename a log column")
    p.add_argument("--ignore", action="append", default=[], metavar="COLUMN", help="skip a log column")
    p.add_argument("--counter-bits", type=int, choices=(16, 32), default=None)
    p.add_argument("--gyro-bias", type=float, default=None,
                   help="rad/s subtracted from the gyro (default: the mean at rest in the log, 0 if none)")
    p.add_argument("--count-delay-ms", type=float, default=0.0,
                   help="replay the counts as they were this long before each row (a PIL log: 17.4, "
                        "the firmware's count latency; docs/characterize.md). Default 0")
    p.add_argument("--start", choices=("truth", "estimate"), default="truth",
                   help="start pose: the ground truth's first (default; the origin without one) or the logged "
                        "estimate's first (to compare with the firmware's own pose)")
    p.add_argument("--no-plots", action="store_true")
    p.add_argument("--no-mcap", action="store_true", help="skip the per-mode MCAP files")
    p.add_argument("--out", required=True, help="output directory")


def run(args) -> int:
    import numpy as np

    from .. import characterize_log as CL
    from .. import outputs
    from ..replay_log import replay_all

    # a mecanav log.csv: the gyro as the master's odometry used it (bias removed at start-up)
    from ..characterize import nominal

    lg = CL.read_any(args.log, CL.parse_mapping(args.map), tuple(args.ignore), args.counter_bits, run_log_gyro="gyro_rate",
                     counts_per_wheel_rad=nominal(args.robot).counts_per_wheel_rad)
    if str(lg.report.get("gyro_column", "")).startswith("gyro_r") and args.gyro_bias is None:
        args.gyro_bias = 0.0
    dest = outputs.check_destination(args.out)
    from ..errors import InputError

    if not (0.0 <= args.count_delay_ms <= 1000.0):
        raise InputError("--count-delay-ms", args.count_delay_ms, "0 .. 1000 ms")
    res = replay_all(lg, args.robot, gyro_bias_radps=args.gyro_bias, count_delay_s=args.count_delay_ms * 1e-3,
                     start=args.start)
    with outputs.AtomicDir(dest) as tmp:
        outputs.write_json(tmp / "replay.json", {k: v for k, v in res.items() if k != "trajectories"})
        for mode, tr in res["trajectories"].items():
            lines = ["t_s,x_m,y_m,theta_rad,slip_wheel"] + [f"{a!r},{b!r},{c!r},{d!r},{e}" for a, b, c, d, e in tr]
            outputs.write_text(tmp / f"trajectory_{mode}.csv", "\n".join(lines) + "\n")
        if not args.no_mcap:
            from ..foxglove import mcap_bytes
            from ..outputs import _write_bytes
            from ..replay_log import mode_log

            for mode, tr in res["trajectories"].items():
                if tr:
                    _write_bytes(tmp / f"trajectory_{mode}.mcap", mcap_bytes(mode_log(lg, tr), {"mode": mode, "log": args.log}))
        if not args.no_plots:
            from ..plots import _figure, _finish, save_png

            fig = _figure()
            ax = fig.subplots()
            for mode, tr in res["trajectories"].items():
                ax.plot([r[1] for r in tr], [r[2] for r in tr], label=mode)
            if lg.truth is not None:
                ax.plot(lg.truth[:, 0], lg.truth[:, 1], "k--", label="ground truth")
            ax.set_xlabel("x (m)")
            ax.set_ylabel("y (m)")
            ax.axis("equal")
            _finish(ax, "paths per odometry mode")
            with open(tmp / "paths.png", "wb") as f:
                save_png(fig, f)
            fig = _figure(7.0, 3.5)
            ax = fig.subplots()
            modes = list(res["slip_events"])
            for j, mode in enumerate(modes):
                for i, (w, ts) in enumerate(res["slip_events"][mode].items()):
                    ax.plot(ts, [j * 5 + i] * len(ts), "|", markersize=8, label=f"{mode} {w}" if ts else None)
            ax.set_yticks([j * 5 + 1.5 for j in range(len(modes))], modes)
            ax.set_xlabel("t (s)")
            ax.set_title("slip events per mode (rows: fl, fr, rl, rr)")
            ax.grid(True, alpha=0.3)
            with open(tmp / "slip_timeline.png", "wb") as f:
                save_png(fig, f)
            if lg.truth is not None:
                fig = _figure(7.0, 4.0)
                ax = fig.subplots()
                for mode, tr in res["trajectories"].items():
                    a = np.asarray([r[:3] for r in tr], dtype=float)
                    k = np.searchsorted(lg.t_s, a[:, 0])
                    ax.plot(a[:, 0], 1000 * np.hypot(a[:, 1] - lg.truth[k, 0], a[:, 2] - lg.truth[k, 1]), label=mode)
                ax.set_xlabel("t (s)")
                ax.set_ylabel("position error (mm)")
                _finish(ax, "residual against the ground truth")
                with open(tmp / "residuals.png", "wb") as f:
                    save_png(fig, f)
    if "final_error_m" not in res:
        print("no ground truth in the log: final poses only (replay.json)")
    for mode, e in res.get("final_error_m", {}).items():
        print(f"{mode:14s} final position error {1000 * e:.2f} mm")
    return 0
