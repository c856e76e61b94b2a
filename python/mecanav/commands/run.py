"""``mecanav run SCENARIO.toml --out DIR [--mode MODE] [--seed N] [--traction on|off]``: one SIL run
written to DIR.

DIR receives ``metrics.json``, ``log.csv`` (one row per position-loop tick), ``route.png``,
``position_error.png``, ``wheel_speeds.png``, ``slip.png`` and ``run.mcap`` (Foxglove), with
``--ros2`` a ROS 2 bag ``ros2/`` and with ``--wpilog`` ``run.wpilog`` (:mod:`mecanav.exports`), all
at once (see :mod:`mecanav.outputs`). A bad scenario stops before anything runs or is written.
"""

from __future__ import annotations

import sys
import time

from ..errors import InputError

NAME = "run"
HELP = "run one scenario in the SIL and write metrics, log, plots and an MCAP file"

MODES = ("open", "single", "nested", "nested-slip-paper", "nested-slip")


def add_arguments(p) -> None:
    p.add_argument("scenario", help="scenario file (TOML)")
    p.add_argument("--out", required=True, help="output directory (new, empty, or a previous run's)")
    p.add_argument("--mode", choices=MODES, default=None,
                   help="controller mode (default: the scenario's)")
    p.add_argument("--seed", type=int, default=None, help="random seed (default: the scenario's)")
    p.add_argument("--traction", choices=("on", "off"), default=None,
                   help="traction control (default: the scenario's controller.traction)")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.add_argument("--no-mcap", action="store_true", help="skip the MCAP file")
    p.add_argument("--ros2", action="store_true", help="also write a ROS 2 bag (DIR/ros2/: metadata.yaml + MCAP)")
    p.add_argument("--wpilog", action="store_true", help="also write DIR/run.wpilog (WPILib data log, AdvantageScope)")
    p.add_argument("--progress", choices=("auto", "always", "never"), default="auto",
                   help="progress bar on stderr: auto = on a terminal, or for runs longer than 10 s")


class ProgressBar:
    """A tqdm bar fed by the SIL's progress callback; accepts ``f(fraction)`` or ``f(done, total)``.

    ``auto``: on a terminal the bar appears after 0.5 s (short runs show nothing); elsewhere (logs,
    CI) it appears only if the run lasts more than 10 s and then updates every 10 s.
    """

    def __init__(self, policy: str = "auto", desc: str = "sim", stream=None):
        from tqdm import tqdm

        stream = stream or sys.stderr
        tty = hasattr(stream, "isatty") and stream.isatty()
        if policy == "never":
            self.bar = None
            return
        self.live = policy == "always" or tty
        if self.live:
            delay, interval = (0.0 if policy == "always" else 0.5), 0.1
        else:
            delay, interval = 10.0, 10.0
        self.bar = tqdm(total=1000, desc=desc, file=stream, delay=delay, mininterval=interval,
                        unit="‰", bar_format="{desc}: {percentage:3.0f}%|{bar}| {elapsed}<{remaining}",
                        leave=False, dynamic_ncols=True)

    def __call__(self, done, total=None) -> None:
        if self.bar is None:
            return
        frac = float(done) / float(total) if total else float(done)
        n = int(round(1000 * min(max(frac, 0.0), 1.0)))
        if n > self.bar.n:
            self.bar.update(n - self.bar.n)
            if n >= 1000 and self.live:
                self.bar.refresh()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def run(args) -> int:
    from .. import outputs, sil

    if args.seed is not None and args.seed < 0:
        raise InputError("--seed", args.seed, "an integer >= 0")
    out = outputs.check_destination(args.out)  # before the run: a bad --out wastes no time
    bar = ProgressBar(args.progress, desc=f"mecanav run {args.scenario}")
    t0 = time.perf_counter()
    try:
        extra = {} if getattr(args, "traction", None) is None else {"traction": args.traction == "on"}
        result = sil.run(args.scenario, mode=args.mode, seed=args.seed, progress=bar, **extra)
    finally:
        bar.close()
    t_sim = time.perf_counter() - t0
    info = outputs.run_info(result, mode=args.mode, seed=args.seed, source=args.scenario)
    outputs.write_run(out, result, plots=not args.no_plots, mcap=not args.no_mcap, info=info,
                      name=str(args.scenario), ros2=args.ros2, wpilog=args.wpilog)
    m = result.metrics
    print(f"wrote {out}  (simulated {m.get('duration_s', float('nan')):.2f} s in {t_sim:.2f} s)")
    for key in ("arrived", "final_error_m", "final_heading_error_rad", "rms_path_error_m",
                "max_path_error_m", "odom_final_error_m", "sim_realtime_factor"):
        if key in m:
            v = m[key]
            print(f"  {key:24s} {v:.4g}" if isinstance(v, float) else f"  {key:24s} {v}")
    return 0
