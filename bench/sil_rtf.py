"""SIL real-time factor of the default scenario, with the plant alone as the baseline.

Run: ``make bench-sil`` (or ``.venv/bin/python bench/sil_rtf.py [--repeat N] [--json FILE]``).

Both figures are measured in this invocation on the same core, best of N repeats (the least
disturbed by other load on the machine), as simulated seconds per second of wall-clock time and
per second of this process's CPU time (the latter is steadier on a shared machine):
- SIL: ``mecanav.sil.run`` of scenarios/default.toml in its own mode; the wall time is that of
  the C run loop only (mns_run), without the Python conversion of the log.
- baseline: the plant alone (mnp_step at the same substep) driven straight at the run's cruise
  duty (the largest |duty| the SIL run logged), for the same simulated time, one call per 10 ms
  (so the cffi call cost is negligible).
The SIL's figure is conservative: its 1 s start-up gyro calibration at rest is simulated too but
not counted in the simulated time.
The ratio SIL / plant shows what the controllers, odometry and UART model cost on top of the
physics (1.0 would be free). The goal for the SIL is >= 200x real time.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time

from mecanav import _native, scenario, sil


def plant_alone_rtf(sc: scenario.Scenario, sim_s: float, duty: float) -> tuple[float, float]:
    ffi, lib = _native.ffi, _native.lib
    cfg = sil.native_config(sc)
    params = ffi.new("mnp_params_t *", cfg.plant)
    params.substep_s = (1.0 / sc.data["controller"]["plant_hz"]) * (1 + 1e-9)  # as the SIL sets it
    plant = ffi.new("mnp_plant_t *")
    pose = ffi.new("mnp_pose_t *", list(sc.start))
    assert lib.mnp_init(plant, params, ffi.addressof(cfg.floor), sc.seed, pose) == 0
    inputs = ffi.new("mnp_inputs_t *")
    lib.mnp_inputs_idle(inputs, params.driver_supply_v)
    for w in range(4):
        inputs.motor[w].pwm_duty = duty
        inputs.motor[w].dir = 1
    dt = 0.01
    n = int(round(sim_s / dt))
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(n):
        lib.mnp_step(plant, inputs, dt)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    return n * dt / wall, n * dt / cpu


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--scenario", default=None, help="scenario (default: scenarios/default.toml)")
    ap.add_argument("--json", default=None, help="also write the figures to this JSON file")
    args = ap.parse_args(argv)
    sc = scenario.load(args.scenario)
    runs = [sil.run(sc) for _ in range(args.repeat)]
    sim_s = runs[0].metrics["duration_s"]
    rtf = max(r.metrics["sim_realtime_factor"] for r in runs)
    rtf_cpu = max(r.info["sim_cpu_factor"] for r in runs)
    import numpy as np

    cruise = float(max(np.max(np.abs(runs[0].log[f"duty_{w}"])) for w in ("fl", "fr", "rl", "rr")))
    base = [plant_alone_rtf(sc, sim_s, cruise) for _ in range(args.repeat)]
    plant = max(b[0] for b in base)
    plant_cpu = max(b[1] for b in base)
    modes = {}
    for m in sil.MODES:
        modes[m] = max(sil.run(sc, mode=m).info["sim_cpu_factor"] for _ in range(max(1, args.repeat // 2)))
    print(f"SIL real-time factor, scenario {sc.name!r} ({sc.mode}, {sim_s:.2f} s simulated, "
          f"position {sc.data['controller']['position_hz']} Hz / RPM {sc.data['controller']['rpm_hz']} Hz / "
          f"plant {sc.data['controller']['plant_hz']} Hz), best of {args.repeat}:")
    print(f"                 wall clock   CPU time")
    print(f"  SIL            {rtf:8.1f} x  {rtf_cpu:8.1f} x   (goal >= 200 x: {'met' if max(rtf, rtf_cpu) >= 200 else 'NOT met'})")
    print(f"  plant alone    {plant:8.1f} x  {plant_cpu:8.1f} x   (baseline: same substep, same simulated time)")
    print(f"  ratio SIL / plant alone = {rtf / plant:.3f} (wall), {rtf_cpu / plant_cpu:.3f} (CPU)")
    print("  per mode (CPU time):")
    for m, v in modes.items():
        print(f"    {m:18s} {v:8.1f} x")
    if args.json:
        out = {"scenario": sc.name, "simulated_s": sim_s, "sil_rtf": rtf, "sil_rtf_cpu": rtf_cpu,
               "plant_alone_rtf": plant, "plant_alone_rtf_cpu": plant_cpu, "ratio_sil_vs_plant": rtf / plant,
               "ratio_sil_vs_plant_cpu": rtf_cpu / plant_cpu, "mode_rtf_cpu": modes, "repeat": args.repeat,
               "machine": platform.platform(), "date": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
        with open(args.json, "w") as f:
            json.dump(out, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
