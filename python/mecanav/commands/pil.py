"""``mecanav pil SCENARIO.toml --out DIR [--mode MODE] [--seed N]``: one processor-in-the-loop run.

The product firmware ELF files (``make firmware``) run on simulated chips (``make pil`` builds the
harness) against the same plant as ``mecanav run``; DIR receives the same files (metrics.json,
log.csv, plots, run.mcap) plus ``pil.json`` (the firmware's reports, loop timings measured on the
marker pins, failsafe timings, link counters) and the harness's raw files under ``harness/``.
The simulated/wall-clock time ratio is printed as ``sim_realtime_factor``.
"""

from __future__ import annotations

import time

from ..errors import InputError

NAME = "pil"
HELP = "run one scenario on the real firmware in simavr (processor in the loop)"


def add_arguments(p) -> None:
    from ..pil import ODOM_MODES

    p.add_argument("scenario", help="scenario file (TOML); [pil.faults] adds faults")
    p.add_argument("--out", required=True, help="output directory (new, empty, or a previous run's)")
    p.add_argument("--mode", choices=tuple(ODOM_MODES), default=None, help="controller mode (default: the scenario's)")
    p.add_argument("--seed", type=int, default=None, help="random seed (default: the scenario's)")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.add_argument("--no-mcap", action="store_true", help="skip the MCAP file")
    p.add_argument("--ros2", action="store_true", help="also write a ROS 2 bag (DIR/ros2/: metadata.yaml + MCAP)")
    p.add_argument("--wpilog", action="store_true", help="also write DIR/run.wpilog (WPILib data log, AdvantageScope)")
    p.add_argument("--pty", action="store_true",
                   help="no scripted route: expose the master's host UART as a pseudo-terminal (path printed) "
                        "for `mecanav connect`, run in real time for the scenario's duration")


def run(args) -> int:
    from pathlib import Path
    import shutil

    from .. import outputs, pil

    if args.seed is not None and args.seed < 0:
        raise InputError("--seed", args.seed, "an integer >= 0")
    out = outputs.check_destination(args.out)
    t0 = time.perf_counter()
    # the harness's scratch folder: removed on exit and on SIGTERM/SIGINT (mecanav.cli); one left
    # by SIGKILL is removed by the next run (mecanav.outputs.work_dir)
    with outputs.work_dir("pil") as wd:
        result = pil.run(args.scenario, mode=args.mode, seed=args.seed, workdir=wd, pty=args.pty)
        t_run = time.perf_counter() - t0
        info = outputs.run_info(result, mode=args.mode, seed=args.seed, source=args.scenario)
        info["runner"] = "pil"
        with outputs.AtomicDir(out) as tmp:
            outputs.write_run_files(tmp, result, plots=not args.no_plots, mcap=not args.no_mcap, info=info,
                                    name=str(args.scenario), ros2=args.ros2, wpilog=args.wpilog)
            outputs.write_json(Path(tmp) / "pil.json", result.info["pil"])
            (Path(tmp) / "harness").mkdir()
            for f in ("pil.cfg", "truth.csv", "host.log", "summary.json", "host_script.txt"):
                if (Path(wd) / f).exists():
                    shutil.copy(Path(wd) / f, Path(tmp) / "harness" / f)
    m = result.metrics
    rep = result.info["pil"]
    print(f"wrote {out}  (simulated {m.get('duration_s', float('nan')):.2f} s in {t_run:.2f} s)")
    for key in ("arrived", "final_error_m", "final_heading_error_rad", "rms_path_error_m",
                "max_path_error_m", "odom_final_error_m"):
        v = m.get(key)
        print(f"  {key:24s} {v:.4g}" if isinstance(v, float) else f"  {key:24s} {v}")
    for key in ("master_cpu_load_pct", "slave0_cpu_load_pct", "slave1_cpu_load_pct", "master_loop_max_us",
                "master_loop_overruns", "loop_overrun_reports", "gyro_fault_reports", "slave_timeout_reports"):
        v = rep.get(key)
        print(f"  {key:24s} {v:.4g}" if isinstance(v, float) else f"  {key:24s} {v}")
    diag = rep.get("firmware_diag", {})
    for chip in ("master", "slave0", "slave1"):
        d = diag.get(chip)
        if d:
            print(f"  {chip + ' firmware load':24s} {d.get('load_pct', float('nan')):.4g} %  (self-measured; "
                  f"overruns {d.get('overruns')})")
    print(f"  {'sim_realtime_factor':24s} {m.get('sim_realtime_factor', float('nan')):.3g}"
          f"  (simulated s per wall-clock s; per CPU-second of the harness: {rep.get('sim_per_cpu_s') or float('nan'):.3g})")
    if rep.get("speeds_differ_from_scenario"):
        print("  note: the master refused the scenario's speed limits; its compiled ones were used "
              f"({rep['speeds_used']})")
    return 0
