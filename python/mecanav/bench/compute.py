"""Compute cost of one odometry update: host time per update per mode (through Python for
mecanav and robotpy-wpimath, interleaved in one process; the C bench), callgrind instruction
counts of both, and the AVR cycles of ``make cycles``."""

from __future__ import annotations

import math
import re
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable, Mapping

from ..modes import odom_mode_values
from ..paths import BUILD_DIR
from ..replay import REFERENCE_GEOMETRY, OdomGeometry, make_odometry
from .cbench import MISSING, area_json, cycles_from_json
from .estimators import wpilib_kinematics


def _interleaved(fns: Mapping[str, Callable[[int], object]], n: int, rounds: int = 7) -> dict:
    """CPU ns of this thread per call of each fn(i), n calls per round, rounds interleaved
    (A B C A B C ...) so that a change of machine load hits every candidate alike; the minimum
    over rounds is kept. CPU time, not wall time: time spent descheduled on the shared machine
    does not count (cache and frequency effects of the load still do)."""
    best = {k: math.inf for k in fns}
    clock = time.thread_time_ns
    for _ in range(rounds):
        for k, fn in fns.items():
            t0 = clock()
            for i in range(n):
                fn(i)
            best[k] = min(best[k], (clock() - t0) / n)
    return best


def wpilib_update_ns(n: int = 20000, geometry: OdomGeometry = REFERENCE_GEOMETRY, *, fns_only: bool = False) -> dict:
    """ns per robotpy-wpimath ``MecanumDriveOdometry.update`` from Python, two figures:
    ``update_only`` (the call with prebuilt Rotation2d / wheel positions: C++ work + pybind11
    call overhead) and ``with_inputs`` (also building those objects from plain floats each tick,
    as a robot loop does). Baseline ``python_call``: an empty Python function call, same loop."""
    from wpimath.geometry import Pose2d, Rotation2d
    from wpimath.kinematics import MecanumDriveOdometry, MecanumDriveWheelPositions

    kin = wpilib_kinematics(geometry)
    p0 = MecanumDriveWheelPositions()
    odo = MecanumDriveOdometry(kin, Rotation2d(0.0), p0, Pose2d())
    m = 1024
    pos, rot = [], []
    for i in range(m):
        p = MecanumDriveWheelPositions()
        d = 0.01 * i
        p.frontLeft, p.frontRight, p.rearLeft, p.rearRight = d, d * 1.01, d * 0.99, d
        pos.append(p)
        rot.append(Rotation2d(0.001 * i))

    def upd(i):
        odo.update(rot[i & (m - 1)], pos[i & (m - 1)])

    def upd_in(i):
        p = MecanumDriveWheelPositions()
        d = 0.01 * (i & (m - 1))
        p.frontLeft, p.frontRight, p.rearLeft, p.rearRight = d, d * 1.01, d * 0.99, d
        odo.update(Rotation2d(0.001 * (i & (m - 1))), p)

    def empty(i):
        return None

    fns = {"update_only_ns": upd, "with_inputs_ns": upd_in, "python_call_ns": empty}
    return fns if fns_only else _interleaved(fns, n)



def mecanav_update_ns(mode: str, n: int = 20000, geometry: OdomGeometry = REFERENCE_GEOMETRY, *,
                      fns_only: bool = False) -> dict:
    """ns per ``mn_odom_update`` called from Python through cffi, like :func:`wpilib_update_ns`:
    ``update_only`` (prebuilt input structs: C work + cffi call overhead) and ``with_inputs``
    (also writing the four counts and the gyro rate from Python floats each tick)."""
    from .. import _native
    from ..errors import check_status

    ffi, lib = _native.ffi, _native.lib
    odometry = make_odometry(geometry, mode)  # keeps the C structs alive
    odo = odometry._c
    pose = ffi.new("mn_pose2d_t *")
    m = 1024
    inputs = []
    for i in range(m):
        x = ffi.new("mn_odom_input_t *")
        x.counts = [40 * i, 41 * i, 39 * i, 40 * i + (7 * i if (i // 50) % 2 else 0)]
        x.gyro_rate_radps = 0.01
        x.gyro_valid = True
        x.setpoint_radps = [20.0, 20.5, 19.5, 20.0]
        x.setpoint_valid = True
        x.motor_cmd = [0.3, 0.3, 0.3, 0.3]
        x.motor_cmd_valid = True
        inputs.append(x)
    update = lib.mn_odom_update
    null = ffi.NULL
    one = ffi.new("mn_odom_input_t *")
    one.gyro_valid = True

    def reset():
        check_status(lib.mn_odom_reset(odo, ffi.new("int32_t[4]"), pose), "mn_odom_reset")

    def upd(i):
        if (i & (m - 1)) == 0:
            reset()
        update(odo, inputs[i & (m - 1)], 0.01, null)

    def upd_in(i):
        j = i & (m - 1)
        if j == 0:
            reset()
        one.counts = [40 * j, 41 * j, 39 * j, 40 * j]
        one.gyro_rate_radps = 0.01
        update(odo, one, 0.01, null)

    fns = {"update_only_ns": upd, "with_inputs_ns": upd_in}
    return fns if fns_only else _interleaved(fns, n)


def callgrind_instructions(mode_value: int, n: int = 2000, exe: Path | None = None) -> float:
    """Instructions per ``mn_odom_update`` (inclusive of its callees) in bench_odom_instr for the
    odometry mode ``mode_value`` (its mn_odom_mode_t value), counted
    by callgrind: (Ir(2n) - Ir(n)) / n, so the set-up cost cancels. A count: load-independent."""
    import shutil
    import tempfile

    exe = exe or (BUILD_DIR / "host" / "bench_odom_instr")
    if not Path(exe).exists():
        raise FileNotFoundError(f"{exe} not built")
    if shutil.which("valgrind") is None:
        raise FileNotFoundError("valgrind not installed")
    totals = []
    with tempfile.TemporaryDirectory() as d:
        for k in (n, 2 * n):
            out = Path(d) / f"cg.{k}"
            p = subprocess.run(["valgrind", "--tool=callgrind", "--toggle-collect=mn_odom_update",
                                f"--callgrind-out-file={out}", str(exe), str(mode_value), str(k)],
                               capture_output=True, text=True, timeout=300)
            if p.returncode == 3:
                raise NotImplementedError(p.stdout.strip())
            if p.returncode != 0:
                raise RuntimeError(f"bench_odom_instr failed: {p.stderr[-500:]}")
            txt = out.read_text()
            mt = re.search(r"^(?:summary|totals):\s*(\d+)", txt, re.M)
            if not mt:
                raise RuntimeError("no totals in callgrind output")
            totals.append(int(mt.group(1)))
    return (totals[1] - totals[0]) / n


_WPILIB_CG_SCRIPT = """
import sys
from wpimath.geometry import Pose2d, Rotation2d, Translation2d
from wpimath.kinematics import MecanumDriveKinematics, MecanumDriveOdometry, MecanumDriveWheelPositions
n = int(sys.argv[1])
kin = MecanumDriveKinematics(Translation2d(0.22, 0.25), Translation2d(0.22, -0.25),
                             Translation2d(-0.22, 0.25), Translation2d(-0.22, -0.25))
odo = MecanumDriveOdometry(kin, Rotation2d(0), MecanumDriveWheelPositions(), Pose2d())
pos, rot = [], []
for i in range(n):
    p = MecanumDriveWheelPositions()
    d = 0.01 * i
    p.frontLeft, p.frontRight, p.rearLeft, p.rearRight = d, d * 1.01 + (0.003 * i if (i // 50) % 2 else 0), d * 0.99, d
    pos.append(p)
    rot.append(Rotation2d(0.001 * i))
for i in range(n):
    odo.update(rot[i], pos[i])
"""
_WPILIB_UPDATE_SYMBOL = "frc::Odometry<frc::MecanumDriveWheelSpeeds, frc::MecanumDriveWheelPositions>::Update*"


def wpilib_callgrind_instructions(n: int = 1000) -> float:
    """Instructions per WPILib C++ ``Odometry<Mecanum...>::Update`` (inclusive: kinematics solve,
    twist exponential), counted by callgrind inside robotpy-wpimath, (Ir(2n) - Ir(n)) / n. Excludes
    the pybind11 call, so it compares with mecanav's C-only count."""
    import shutil
    import tempfile

    if shutil.which("valgrind") is None:
        raise FileNotFoundError("valgrind not installed")
    totals = []
    with tempfile.TemporaryDirectory() as d:
        script = Path(d) / "wpi.py"
        script.write_text(_WPILIB_CG_SCRIPT)
        for k in (n, 2 * n):
            out = Path(d) / f"cg.{k}"
            p = subprocess.run(["valgrind", "--tool=callgrind", f"--toggle-collect={_WPILIB_UPDATE_SYMBOL}",
                                f"--callgrind-out-file={out}", sys.executable, str(script), str(k)],
                               capture_output=True, text=True, timeout=600)
            if p.returncode != 0:
                raise RuntimeError(f"callgrind on robotpy-wpimath failed: {p.stderr[-300:]}")
            mt = re.search(r"^(?:summary|totals):\s*(\d+)", out.read_text(), re.M)
            if not mt:
                raise RuntimeError("no totals in callgrind output")
            totals.append(int(mt.group(1)))
    if totals[1] <= totals[0]:
        raise RuntimeError(f"callgrind saw no WPILib update calls (symbol {_WPILIB_UPDATE_SYMBOL!r} not found?)")
    return (totals[1] - totals[0]) / n


def compute_bench(callgrind: bool = True) -> dict:
    """Host time per odometry update (C bench; through Python for mecanav and WPILib), instruction
    counts (callgrind), AVR cycles (build/cycles.json)."""
    rows: list[dict] = []
    out: dict = {"rows": rows}
    fns = {f"wpilib/{k}": f for k, f in wpilib_update_ns(fns_only=True).items()}
    try:
        for m in odom_mode_values():
            fns.update({f"{m}/{k}": f for k, f in mecanav_update_ns(m, fns_only=True).items()})
    except MISSING as exc:
        out["mecanav_python"] = {"unavailable": f"{type(exc).__name__}: {exc}"}
    timed = _interleaved(fns, 20000)
    wp = {k.split("/", 1)[1]: v for k, v in timed.items() if k.startswith("wpilib/")}
    out["wpilib"] = wp
    out["timing_method"] = "thread CPU time, min over 7 interleaved rounds of 20,000 calls each"
    rows.append({"what": "Python call baseline (empty function)", "value": wp["python_call_ns"], "unit": "ns",
                 "kind": "CPU timing (baseline)", "includes": "Python loop + call"})
    rows.append({"what": "WPILib MecanumDriveOdometry.update (Python)", "value": wp["update_only_ns"], "unit": "ns",
                 "kind": "CPU timing, ratio 1.00", "includes": "C++ update + pybind11 call, prebuilt inputs"})
    rows.append({"what": "WPILib update + building its inputs (Python)", "value": wp["with_inputs_ns"],
                 "unit": "ns", "kind": "CPU timing, ratio 1.00", "includes": "Rotation2d + WheelPositions from floats"})
    if "mecanav_python" not in out:
        mn = {m: {k.split("/", 1)[1]: v for k, v in timed.items() if k.startswith(m + "/")} for m in odom_mode_values()}
        out["mecanav_python"] = mn
        for m, v in mn.items():
            rows.append({"what": f"mecanav mn_odom_update {m} (Python)", "value": v["update_only_ns"], "unit": "ns",
                         "kind": f"CPU timing, ratio {v['update_only_ns'] / wp['update_only_ns']:.2f} vs WPILib",
                         "includes": "C update + cffi call, prebuilt inputs"})
        for m, v in mn.items():
            rows.append({"what": f"mecanav {m} + writing inputs (Python)", "value": v["with_inputs_ns"], "unit": "ns",
                         "kind": f"CPU timing, ratio {v['with_inputs_ns'] / wp['with_inputs_ns']:.2f} vs WPILib",
                         "includes": "counts + gyro set from Python each tick"})
    c = area_json("bench_odometry.json", "odometry", ["--json"])
    out["c_bench_odometry"] = c
    for m, v in (c.get("modes") or {}).items():
        rows.append({"what": f"bench_odometry (C): {m}", "value": v.get("ns_per_update"), "unit": "ns",
                     "kind": f"timing, ratio {v.get('ratio_vs_wheels', float('nan')):.2f} vs wheels (same run)",
                     "includes": "C only, incl. report"})
    instr: dict = {} if callgrind else {"unavailable": "callgrind counts not requested"}
    for m, value in (odom_mode_values().items() if callgrind else ()):
        try:
            instr[m] = callgrind_instructions(value)
        except MISSING + (RuntimeError, subprocess.TimeoutExpired) as exc:
            instr = {"unavailable": f"{type(exc).__name__}: {exc}"}
            break
    try:
        if not callgrind:
            raise NotImplementedError("callgrind counts not requested")
        wpi_instr = wpilib_callgrind_instructions()
    except MISSING + (RuntimeError, subprocess.TimeoutExpired) as exc:
        wpi_instr = None
        out["wpilib_instructions_per_update"] = {"unavailable": f"{type(exc).__name__}: {exc}"}
    else:
        out["wpilib_instructions_per_update"] = wpi_instr
        rows.append({"what": "WPILib C++ Odometry::Update: x86-64 instructions / update", "value": wpi_instr,
                     "unit": "instr", "kind": "count (callgrind), ratio 1.00",
                     "includes": "C++ only (kinematics solve + twist exp), robotpy-wpimath wheel build"})
    out["instructions_per_update"] = instr
    if "unavailable" not in instr:
        for m, v in instr.items():
            ratio = f", ratio {v / wpi_instr:.2f} vs WPILib" if wpi_instr else ""
            rows.append({"what": f"mecanav {m}: x86-64 instructions / update", "value": v, "unit": "instr",
                         "kind": f"count (callgrind){ratio}", "includes": "mn_odom_update + callees, C only, -O2"})
    cyc = cycles_from_json()
    if cyc is not None:
        out["avr_cycles"] = cyc
        flat = _flatten(cyc)
        for k, v in flat.items():
            if not isinstance(v, (int, float)) or isinstance(v, bool):
                continue
            if k.startswith(("conditions.", "goals.")) or "_max" in k or k.endswith("_per_s"):
                continue
            unit = "%" if k.endswith("_pct") else ("" if "overruns" in k else "cycles")
            rows.append({"what": f"AVR {k}", "value": v, "unit": unit, "kind": "count (simavr)" if unit == "cycles" else "simavr",
                         "includes": "build/cycles.json (make cycles), 16 MHz"})
    else:
        out["avr_cycles"] = {"unavailable": "build/cycles.json not present (make cycles)"}
    return out


def _flatten(d: Mapping, prefix: str = "") -> dict:
    out: dict = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(_flatten(v, key + "."))
        else:
            out[key] = v
    return out

